"""The MSSP slave's inlined byte hooks behave exactly like the general path they short-cut.

One scripted session (good and bad frames, STATUS reads, a LATCH to two slaves, Timer3 ticks in
between) runs twice: with the hooks as they are, and with each fast hook replaced by its general
form; every reply, stretch, end cycle, clock, busy count, ISR count and RAM value must agree.
"""

from __future__ import annotations

from dataclasses import asdict

import pytest

from emulator.pic18.mssp import MSSP, SLAVE_MODES, SSPEN, SSPM_MASK
from protocol import frames as F
from protocol.pec import Pec
from protocol.transaction import I2CMessage, Transaction, i2c_rdwr
from tests.firmware.test_slave_rig import L_ADDR, R_ADDR, SlaveRig

W = I2CMessage.write
R = I2CMessage.read


def _with_pec(addr: int, body: bytes) -> bytes:
    return body + bytes([Pec([addr << 1]).update(body).value])


def _session() -> list[object]:
    rig = SlaveRig(R_ADDR, L_ADDR)
    seen: list[object] = []

    def send(txn: Transaction) -> None:
        done = rig.send(txn)
        seen.append((done.result, done.stretch, done.end_cycle))

    for seq, torque in ((1, 1.0), (2, -3.5), (3, 0.25)):
        for addr in (R_ADDR, L_ADDR):
            send(F.command_transaction(addr, F.Command(seq, torque, enable=True)))
        send(F.latch_transaction(seq))
        send(F.status_request(R_ADDR))
        rig.run(120_000)  # at least one Timer3 tick and its main-loop work
    body = bytes([F.Register.COMMAND, 9, 1, 0, 1])
    send(Transaction((W(R_ADDR, body + bytes([0x00])),)))          # bad PEC
    send(Transaction((W(R_ADDR, bytes([0x7E, 1, 2])),)))          # unknown register
    send(Transaction((R(R_ADDR, 4),)))                              # read, no pointer
    send(i2c_rdwr(W(L_ADDR, bytes([F.Register.STATUS])), R(L_ADDR, 13)))  # reads past the PEC
    send(Transaction((W(R_ADDR, _with_pec(R_ADDR, body) + b"\x55"),)))   # bytes after the PEC
    send(F.status_request(L_ADDR))
    for mcu, fw in zip(rig.mcus, rig.fws, strict=True):
        sm = fw.smbus
        seen.append((mcu.now, mcu.busy_cycles, mcu.isr_high_count, mcu.isr_low_count,
                     asdict(fw.ram), int(sm.state), sm.crc, sm.frames_ok, sm.frames_bad))
    return seen


@pytest.mark.parametrize("hook,general", [("i2c_write", "_write_general"),
                                          ("i2c_master_ack", "_master_ack_general")])
def test_mssp_fast_hook_matches_general_path(monkeypatch: pytest.MonkeyPatch, hook: str,
                                             general: str) -> None:
    fast = _session()
    monkeypatch.setattr(MSSP, hook, getattr(MSSP, general))
    assert _session() == fast


def test_mssp_fast_condition_matches_general_path(monkeypatch: pytest.MonkeyPatch) -> None:
    fast = _session()

    def general(self: MSSP, cycle: int, set_bit: int, clear_bit: int) -> None:
        con1 = self._con1.raw
        if con1 & SSPEN and con1 & SSPM_MASK in SLAVE_MODES:
            self._condition_general(cycle, set_bit, clear_bit, con1)

    monkeypatch.setattr(MSSP, "_condition", general)
    assert _session() == fast

