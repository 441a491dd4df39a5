"""Master firmware with the real servo-slave firmware (firmware/slave.py) on the virtual bus."""

from __future__ import annotations

import pytest

from emulator.pic18.device import PIC18F452
from firmware.master import TICK_CYCLES, MasterFirmware
from firmware.reference import ControllerGains
from protocol.frames import TORQUE
from protocol.timing import BusTiming
from tests.firmware.test_master_support import FOSC, LEFT_ADDR, RIGHT_ADDR, SpyBus

slave_mod = pytest.importorskip("firmware.slave", reason="slave firmware not present")
pytest.importorskip("firmware.law_fixed", reason="fixed law not present")

ADC = (560, 530, 540)
TICKS = 5


def _rig() -> tuple[PIC18F452, MasterFirmware, SpyBus, list[PIC18F452]]:
    bus = SpyBus(timing=BusTiming(), fosc_hz=FOSC)
    fw = MasterFirmware(law_params={"gains": ControllerGains()})
    master = PIC18F452(fw, name="master")
    master.mssp.bus = bus
    for ch, counts in enumerate(ADC):
        master.adc.set_input_counts(ch, counts)
    slaves = []
    for addr in (RIGHT_ADDR, LEFT_ADDR):
        s = PIC18F452(slave_mod.SlaveFirmware(addr), name=f"slave{addr:02x}")
        s.start()
        bus.attach(s.mssp)
        slaves.append(s)
    return master, fw, bus, slaves


def test_master_with_real_slaves_every_transaction_succeeds_and_seq_echoes() -> None:
    master, fw, bus, (right, left) = _rig()
    master.run_until((TICKS + 1) * TICK_CYCLES - 1)
    recs = fw.take_records()
    assert len(recs) == TICKS and all(r.law_ran and not r.faulted and r.retries == 0
                                      for r in recs)
    assert len(bus.seen) == 5 * TICKS and all(s.result.ok for s in bus.seen)
    # STATUS of tick k echoes the seq latched at tick k-1 (0 before the first LATCH).
    assert [r.status_right.seq for r in recs if r.status_right] == list(range(TICKS))
    assert [r.status_left.seq for r in recs if r.status_left] == list(range(TICKS))
    # The slaves hold the last tick's torques as their active command.
    assert right.firmware.ram.act_torque == recs[-1].T1_raw  # type: ignore[union-attr]
    assert left.firmware.ram.act_torque == recs[-1].T2_raw  # type: ignore[union-attr]
    assert recs[-1].status_right is not None and recs[-1].status_right.enabled


def test_master_with_real_slaves_safe_stop_disables_both_outputs() -> None:
    master, fw, _bus, (right, left) = _rig()
    master.run_until(3 * TICK_CYCLES - 1)
    assert fw.safe_stop(master)
    master.run_until(4 * TICK_CYCLES - 1)
    for s in (right, left):
        st = s.firmware.status()  # type: ignore[union-attr]
        assert not st.enabled and st.duty == 0
    assert fw.last_record is not None and fw.last_record.T1_raw == 0
    assert TORQUE.from_raw(fw.last_record.T2_raw) == 0.0
