"""The slave's SMBus side on the device model: frames in, PEC, NACK, STATUS out."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.slave_ram import (
    CMD_BRAKE,
    CMD_CLEAR_FAULT,
    CMD_ENABLE,
    ST_BRAKE,
    ST_ENABLED,
    ST_OVERFLOW,
    ST_PEC_ERROR,
    ST_SATURATED,
    ST_WATCHDOG,
    SlaveRam,
)
from firmware.slave_smbus import CRC8_TABLE, FILL_BYTE
from protocol import frames as F
from protocol.pec import Pec
from protocol.transaction import I2CMessage, i2c_rdwr
from tests.firmware.test_slave_rig import R_ADDR, SlaveRig

W = I2CMessage.write
R = I2CMessage.read


def _raw_command(seq: int = 1, torque: float = 1.0, flags: int = CMD_ENABLE) -> bytearray:
    """Data bytes of a COMMAND write (register .. PEC) with a correct PEC."""
    body = bytearray([F.Register.COMMAND, seq, flags]) + F.TORQUE.build(torque)
    return body + bytes([Pec([R_ADDR << 1]).update(body).value])


@settings(max_examples=30, deadline=None)
@given(st.binary(min_size=1, max_size=12))
def test_crc8_table_any_bytes_matches_protocol_pec(data: bytes) -> None:
    crc = 0
    for b in data:
        crc = CRC8_TABLE[crc ^ b]
    assert crc == Pec(data).value


def test_flag_masks_match_the_protocol_frames() -> None:
    cmd = F.build_command(R_ADDR, F.Command(1, 0.0, enable=True, brake=True, clear_fault=True))
    assert cmd[3] == CMD_ENABLE | CMD_BRAKE | CMD_CLEAR_FAULT
    masks = {"enabled": ST_ENABLED, "brake": ST_BRAKE, "watchdog": ST_WATCHDOG,
             "pec_error": ST_PEC_ERROR, "overflow": ST_OVERFLOW, "saturated": ST_SATURATED}
    for name, mask in masks.items():
        reply = F.build_status_reply(R_ADDR, F.Status(0, 0, 0.0, 0, **{name: True}))
        assert reply[1] == mask, name
    ram = SlaveRam(out_enabled=1, f_pec=1)
    assert ram.status_flags() == ST_ENABLED | ST_PEC_ERROR


def test_slave_good_command_is_acked_and_pending_not_applied() -> None:
    rig = SlaveRig()
    done = rig.command(3, 1.0)
    assert done.result.ok
    ram = rig.fw.ram
    assert (ram.pend_valid, ram.pend_seq, ram.pend_torque) == (1, 3, F.TORQUE.to_raw(1.0))
    assert ram.act_flags == 0 and ram.duty == 0


def test_slave_command_then_latch_applies_duty_and_echoes_seq() -> None:
    rig = SlaveRig()
    rig.drive(7, 1.0)
    st_, done = rig.status()
    assert done.result.ok
    assert (st_.seq, st_.duty, st_.enabled, st_.pec_error) == (7, 32, True, False)


def test_slave_latch_with_other_seq_keeps_the_old_output() -> None:
    rig = SlaveRig()
    rig.drive(1, 1.0)
    rig.command(2, -2.0)
    assert rig.latch(3).result.ok
    st_, _ = rig.status()
    assert (st_.seq, st_.duty) == (1, 32)
    assert rig.fw.ram.pend_valid == 1


def test_slave_command_bad_pec_sets_flag_and_is_discarded() -> None:
    rig = SlaveRig()
    data = _raw_command(seq=4, torque=2.0)
    data[-1] ^= 0x01
    done = rig.send(i2c_rdwr(W(R_ADDR, data)))
    assert done.result.ok  # the PEC byte itself is ACKed: the hardware ACKs before the ISR sees it
    assert rig.fw.ram.pend_valid == 0
    assert rig.latch(4).result.ok
    st_, _ = rig.status()
    assert (st_.pec_error, st_.duty, st_.seq) == (True, 0, 0)


def test_slave_latch_bad_pec_sets_flag_and_keeps_pending() -> None:
    rig = SlaveRig()
    rig.command(5, 1.0)
    wire = bytearray(F.build_latch(5)[1:])
    wire[-1] ^= 0x80
    rig.send(i2c_rdwr(W(0x00, wire)))
    st_, _ = rig.status()
    assert (st_.pec_error, st_.duty) == (True, 0)
    assert rig.fw.ram.pend_valid == 1


def test_slave_unknown_register_nacks_next_byte_and_sets_flag() -> None:
    rig = SlaveRig()
    done = rig.send(i2c_rdwr(W(R_ADDR, b"\x07\x01\x02")))
    assert done.result.first_nack() == (0, 2)
    assert rig.fw.ram.f_pec == 1


def test_slave_after_a_rejected_frame_the_next_transaction_is_acked() -> None:
    rig = SlaveRig()
    rig.send(i2c_rdwr(W(R_ADDR, b"\x07")))  # a lone unknown register: SSPOV cleared at STOP
    assert rig.mcu.sfr.SSPCON1bits.SSPOV == 0
    rig.drive(1, 1.0)
    assert rig.fw.ram.duty == 32


def test_slave_reserved_flag_bits_nack_the_torque_and_discard() -> None:
    rig = SlaveRig()
    data = _raw_command(flags=CMD_ENABLE | 0x08)
    done = rig.send(i2c_rdwr(W(R_ADDR, data)))
    assert done.result.first_nack() == (0, 4)
    assert rig.fw.ram.pend_valid == 0 and rig.fw.ram.f_pec == 1


def test_slave_bytes_after_the_pec_are_nacked_and_the_command_discarded() -> None:
    rig = SlaveRig()
    done = rig.send(i2c_rdwr(W(R_ADDR, _raw_command() + b"\x00\x00")))
    assert done.result.first_nack() == (0, 8)  # the first extra byte reveals it: ACKed
    assert rig.fw.ram.pend_valid == 0 and rig.fw.ram.f_pec == 1


def test_slave_truncated_command_sets_flag() -> None:
    rig = SlaveRig()
    assert rig.send(i2c_rdwr(W(R_ADDR, _raw_command()[:4]))).result.ok
    assert rig.fw.ram.pend_valid == 0 and rig.fw.ram.f_pec == 1


def test_slave_other_general_call_is_nacked_without_flag() -> None:
    rig = SlaveRig()
    done = rig.send(i2c_rdwr(W(0x00, b"\x06\x00")))  # general-call reset: not implemented
    assert done.result.first_nack() == (0, 2)
    assert rig.fw.ram.f_pec == 0


def test_slave_status_reply_bytes_have_valid_pec_over_both_addresses() -> None:
    rig = SlaveRig()
    rig.drive(9, -1.0, brake=False)
    rig.mcu.encoder.feed_counts(0, 1000)
    rig.run(100_000)
    _, done = rig.status()
    ram = rig.fw.ram
    expect = F.Status(seq=9, encoder=-1000, speed=F.SPEED.from_raw(ram.speed), duty=ram.duty,
                      enabled=True)
    assert done.result.read_data[0] == F.build_status_reply(R_ADDR, expect)
    assert ram.speed < 0 and ram.duty < -32  # reversing: back-EMF adds to the negative torque


def test_slave_read_without_pointer_sends_fill_and_sets_flag() -> None:
    rig = SlaveRig()
    done = rig.send(i2c_rdwr(R(R_ADDR, 3)))
    assert done.result.read_data[0] == bytes([FILL_BYTE] * 3)
    assert rig.fw.ram.f_pec == 1


def test_slave_clear_fault_command_clears_pec_error() -> None:
    rig = SlaveRig()
    rig.send(i2c_rdwr(W(R_ADDR, b"\x09")))
    rig.drive(2, 0.5, clear_fault=True)
    st_, _ = rig.status()
    assert not st_.pec_error and st_.seq == 2


def test_slave_two_slaves_switch_on_the_same_cycle_at_latch() -> None:
    rig = SlaveRig(R_ADDR, F.LEFT_WHEEL_ADDR)
    writes: list[list[int]] = [[], []]
    for k, mcu in enumerate(rig.mcus):
        mcu.regs.hook("CCPR1L", write=lambda o, n, k=k, m=mcu: writes[k].append(m.now))
    for fw in rig.fws:
        rig.command(1, 2.0, addr=fw.addr)
    latch = rig.latch(1)
    first = [w[0] for w in writes]
    assert first[0] == first[1] > latch.end_cycle - 1
    assert [fw.ram.duty for fw in rig.fws] == [64, 64]


@pytest.mark.parametrize("bus_hz", [F.STANDARD_MODE_HZ, F.FAST_MODE_HZ])
def test_slave_status_round_trip_at_both_bus_rates(bus_hz: int) -> None:
    rig = SlaveRig(bus_hz=bus_hz)
    rig.drive(11, 0.25)
    st_, done = rig.status()
    assert done.result.ok and (st_.seq, st_.duty) == (11, 8)


def test_slave_driven_by_a_master_mcu_blocking_driver() -> None:
    from emulator.pic18.device import PIC18F452

    rig = SlaveRig()
    master = PIC18F452(name="master")
    master.mssp.bus = rig.bus
    master.sfr.SSPADD = 99  # 100 kHz at 40 MHz
    master.sfr.SSPCON1 = 0x28  # SSPEN, master mode
    master.run_until(rig.now)
    m = master.mssp
    assert m.master_transfer(F.command_transaction(R_ADDR, F.Command(8, 1.0))).ok
    assert m.master_transfer(F.latch_transaction(8)).ok
    master.spend(2_000)
    st_ = F.parse_status_result(m.master_transfer(F.status_request(R_ADDR)))
    assert (st_.seq, st_.duty) == (8, 32)
