"""MSSP I2C conformance: master (transaction- and SFR-level) against MSSP slaves on the virtual
bus, driven by manual clocks and the test firmware of test_mssp_firmware.py."""

from __future__ import annotations

import pytest

from emulator.errors import BusError, BusTimeoutError, ConfigError, UnimplementedPeripheral
from emulator.pic18.mssp import MSSP
from protocol.transaction import I2CMessage, i2c_rdwr
from tests.emulator.test_mssp_firmware import (
    SSPEN_SLAVE7,
    EchoSlave,
    RegisterFileSlave,
    SfrMaster,
    StubMcu,
    enable_slave,
    rig,
)

W = I2CMessage.write
R = I2CMessage.read


# -- transaction-level master ------------------------------------------------------------------
def test_master_transfer_six_byte_write_100khz_charges_5600_cycles() -> None:
    master, bus, [slave] = rig((0x20, EchoSlave()))
    master.sched.advance(1234)
    res = master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01\x02\x03\x04\x05")))
    assert res.ok
    assert master.sched.now == 1234 + 5600
    assert bytes(slave.firmware.rx) == b"\x01\x02\x03\x04\x05"


def test_master_transfer_400khz_bit_is_25_cycles() -> None:
    master, _bus, _ = rig((0x20, EchoSlave()), bus_hz=400_000)
    assert master.sfr.SSPADD == 24
    master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01")))
    assert master.sched.now == (1 + 18 + 1) * 25


def test_master_transfer_absent_device_address_nack() -> None:
    master, bus, [slave] = rig((0x20, EchoSlave()))
    res = master.mssp.master_transfer(i2c_rdwr(W(0x33, b"\x01\x02")))
    assert res.first_nack() == (0, 0)
    assert master.sfr.SSPCON2bits.ACKSTAT == 1 and master.sfr.SSPSTATbits.P == 1
    assert master.sched.now == 1100 and slave.firmware.isr_count == 0


def test_master_transfer_echo_write_then_read_back_with_stretch() -> None:
    fw = EchoSlave(isr_cycles=150)
    master, _bus, [slave] = rig((0x20, fw))
    res = master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\xa1\xb2"), R(0x20, 2)))
    assert res.ok and res.read_data == (b"\xa1\xb2",)
    # the read address and the first master ACK stretch by the ISR's cost (150 cycles each)
    assert master.sched.now == (1 + 3 * 9 + 1 + 3 * 9 + 1) * 100 + 2 * 150


def test_slave_transmit_stretch_equals_isr_cycle_cost() -> None:
    for cost in (0, 37, 420):
        master, bus, _ = rig((0x20, EchoSlave(isr_cycles=cost)))
        done = bus.transfer(i2c_rdwr(R(0x20, 3)), 0)
        assert done.stretch == ({(0, 0): cost, (0, 1): cost, (0, 2): cost} if cost else {})
        assert done.duration == (2 + 4 * 9) * 100 + 3 * cost


def test_slave_isr_did_not_read_sspbuf_second_byte_nacked_sspov_set() -> None:
    master, _bus, [slave] = rig((0x20, EchoSlave(read_sspbuf=False)))
    res = master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01\x02")))
    # the address is loaded (BF = 1) and never read: the first data byte overflows
    assert res.first_nack() == (0, 1)
    assert slave.sfr.SSPCON1bits.SSPOV == 1
    assert slave.sfr.SSPBUF == 0x40  # still the address byte: the NACKed byte was not loaded


def test_slave_isr_too_slow_reads_sspbuf_after_next_byte_nacks() -> None:
    # The ISR reads SSPBUF 1000 cycles after the byte, but the next byte ends 900 later:
    # as of that bus event BF was still 1, though the atomic ISR has already run.
    master, _bus, [slave] = rig((0x20, EchoSlave(isr_cycles=1000)))
    res = master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01\x02")))
    assert res.first_nack() == (0, 1)
    assert slave.sfr.SSPCON1bits.SSPOV == 1


def test_slave_isr_just_in_time_acks() -> None:
    master, _bus, [slave] = rig((0x20, EchoSlave(isr_cycles=899)))
    res = master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01\x02")))
    assert res.ok and slave.sfr.SSPCON1bits.SSPOV == 0


def test_slave_sspov_set_nacks_until_firmware_clears_it() -> None:
    master, _bus, [slave] = rig((0x20, EchoSlave()))
    slave.regs["SSPCON1"].raw |= 0x40
    assert master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01"))).first_nack() == (0, 0)
    slave.sfr.SSPCON1bits.SSPOV = 0
    master.sched.advance(10)
    assert master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01"))).ok


def test_slave_general_call_acked_only_with_gcen() -> None:
    master, bus, slaves = rig((0x20, EchoSlave()), (0x21, EchoSlave()), gcen=True)
    res = master.mssp.master_transfer(i2c_rdwr(W(0x00, b"\x06\x07")))
    assert res.ok
    assert [bytes(s.firmware.rx) for s in slaves] == [b"\x06\x07", b"\x06\x07"]
    for s in slaves:
        s.sfr.SSPCON2bits.GCEN = 0
    master.sched.advance(10)
    assert master.mssp.master_transfer(i2c_rdwr(W(0x00, b"\x06"))).first_nack() == (0, 0)


def test_slave_register_file_pointer_write_then_read() -> None:
    master, _bus, [slave] = rig((0x30, RegisterFileSlave()))
    m = master.mssp
    assert m.master_transfer(i2c_rdwr(W(0x30, b"\x04\x11\x22\x33"))).ok
    assert bytes(slave.firmware.regs[4:7]) == b"\x11\x22\x33"
    res = m.master_transfer(i2c_rdwr(W(0x30, b"\x05"), R(0x30, 2)))
    assert res.read_data == (b"\x22\x33",)


def test_slave_sen_stretches_receive_by_isr_cost() -> None:
    master, bus, [slave] = rig((0x20, EchoSlave(isr_cycles=55)))
    slave.sfr.SSPCON2bits.SEN = 1
    done = bus.transfer(i2c_rdwr(W(0x20, b"\x01\x02")), 0)
    assert done.result.ok and done.stretch == {(0, 0): 55, (0, 1): 55, (0, 2): 55}


def test_slave_status_bits_after_write_address_and_data() -> None:
    s = StubMcu()
    mssp = MSSP(s.regs, s.sched)
    enable_slave(s, 0x20)
    assert mssp.i2c_address(0x40, 100).ack
    assert (s.sfr.SSPSTATbits.D_A, s.sfr.SSPSTATbits.R_W, s.sfr.SSPSTATbits.BF) == (0, 0, 1)
    assert s.sfr.PIR1bits.SSPIF == 1
    assert s.sfr.SSPBUF == 0x40 and s.sfr.SSPSTATbits.BF == 0
    assert mssp.i2c_write(0x99, 1000).ack
    assert (s.sfr.SSPSTATbits.D_A, s.sfr.SSPBUF) == (1, 0x99)


def test_slave_start_stop_bits_and_sp_interrupts() -> None:
    fw = EchoSlave()
    s = StubMcu(fw)
    mssp = MSSP(s.regs, s.sched, cpu=s)
    enable_slave(s, 0x20, sp_ints=True)
    mssp.i2c_start(100, repeated=False)
    assert s.sfr.SSPSTATbits.S == 1 and s.sfr.SSPSTATbits.P == 0
    mssp.i2c_stop(500)
    assert s.sfr.SSPSTATbits.P == 1 and s.sfr.SSPSTATbits.S == 0
    assert s.isr_entries == [100, 500]


def test_slave_transmit_without_cpu_never_sets_ckp_times_out() -> None:
    s = StubMcu()
    mssp = MSSP(s.regs, s.sched)
    enable_slave(s, 0x20)
    with pytest.raises(BusTimeoutError, match="CKP"):
        mssp.i2c_address(0x41, 100)


def test_slave_disabled_does_not_respond() -> None:
    s = StubMcu()
    mssp = MSSP(s.regs, s.sched)
    s.sfr.SSPADD = 0x40
    assert not mssp.responds_to(0x20)
    s.sfr.SSPCON1 = SSPEN_SLAVE7
    assert mssp.responds_to(0x20) and not mssp.responds_to(0x21) and not mssp.responds_to(0)


@pytest.mark.parametrize("sspm", [0b0000, 0b0101, 0b0111, 0b1111, 0b1011, 0b1001])
def test_mssp_unimplemented_mode_enabled_raises(sspm: int) -> None:
    s = StubMcu()
    MSSP(s.regs, s.sched)
    s.sfr.SSPCON1 = sspm  # selecting while disabled is fine (the reset value is SPI)
    with pytest.raises(UnimplementedPeripheral, match="SSPM"):
        s.sfr.SSPCON1 = 0x20 | sspm


def test_master_transfer_wrong_sspadd_raises_config_error() -> None:
    master, _bus, _ = rig((0x20, EchoSlave()))
    master.sfr.SSPADD = 24
    with pytest.raises(ConfigError, match="SSPADD"):
        master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01")))


def test_master_transfer_in_slave_mode_raises_bus_error() -> None:
    s = StubMcu()
    mssp = MSSP(s.regs, s.sched)
    enable_slave(s, 0x20)
    with pytest.raises(BusError, match="master"):
        mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01")))


def test_master_start_during_transfer_raises_bus_error() -> None:
    master, bus, _ = rig((0x20, EchoSlave()))
    bus.transfer(i2c_rdwr(W(0x20, b"\x01\x02")), 0)  # another master held the bus until 2900
    master.sched.advance(100)
    with pytest.raises(BusError, match="START during a transfer"):
        master.mssp.master_transfer(i2c_rdwr(W(0x20, b"\x01")))


# -- SFR-level master --------------------------------------------------------------------------
def test_sfr_master_write_sequence_timing_and_ackstat() -> None:
    master, bus, [slave] = rig((0x20, EchoSlave()))
    d = SfrMaster(master)
    d.start()
    assert master.sched.now == 100 and master.sfr.SSPSTATbits.S == 1
    assert master.sfr.SSPCON2bits.SEN == 0
    assert d.send(0x40) and master.sched.now == 1000
    assert d.send(0x5A) and master.sched.now == 1900
    d.stop()
    assert master.sched.now == 2000 and master.sfr.SSPSTATbits.P == 1
    assert bytes(slave.firmware.rx) == b"\x5a"
    assert bus.stats()["transactions"] == 1 and bus.stats()["busy_cycles"] == 2000


def test_sfr_master_absent_address_ackstat_set() -> None:
    master, _bus, _ = rig((0x20, EchoSlave()))
    d = SfrMaster(master)
    d.start()
    assert not d.send(0x66)
    assert master.sfr.SSPCON2bits.ACKSTAT == 1
    d.stop()


def test_sfr_master_read_with_restart_matches_echo() -> None:
    master, _bus, _ = rig((0x20, EchoSlave(isr_cycles=40)))
    d = SfrMaster(master, gap=5)
    d.start()
    d.send(0x40)
    d.send(0x77)
    d.send(0x88)
    d.restart()
    assert d.send(0x41)
    got = [d.recv(ack=True), d.recv(ack=False)]
    d.stop()
    assert got == [0x77, 0x88]


def test_sfr_master_sspbuf_write_while_busy_sets_wcol() -> None:
    master, _bus, _ = rig((0x20, EchoSlave()))
    master.sfr.SSPCON2bits.SEN = 1
    master.sfr.SSPBUF = 0x40
    assert master.sfr.SSPCON1bits.WCOL == 1


def test_sfr_master_sequence_bit_while_busy_is_ignored() -> None:
    master, _bus, _ = rig((0x20, EchoSlave()))
    master.sfr.SSPCON2bits.SEN = 1
    master.sfr.SSPCON2bits.PEN = 1
    assert master.sfr.SSPCON2bits.PEN == 0 and master.sfr.SSPCON2bits.SEN == 1
