"""Test firmware for the MSSP tests (no tests here): a stand-in MCU, an echo slave, a
register-file slave and an SFR-level master driver.

``StubMcu`` stands in for ``emulator.pic18.device.PIC18F452`` with just what the MSSP needs: an
SfrFile (``regs``/``sfr``), a manual clock (``sched``), ``spend``/``run_until``/``wait_until`` and
dispatch of the peripheral interrupt to ``firmware.isr(mcu)`` while GIE and PEIE are set. The
ISR runs atomically, spending its cycles, as the device model runs Python firmware.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from emulator.bus import open_bus
from emulator.bus.virtual import VirtualBus
from emulator.clock import NEVER, ManualClock
from emulator.errors import BusTimeoutError
from emulator.pic18.mssp import MSSP
from emulator.pic18.sfr import pic18f452_file
from protocol.timing import BusTiming

FOSC = 40_000_000
SSPEN_SLAVE7 = 0x20 | 0x10 | 0b0110  # SSPEN | CKP | 7-bit slave
SSPEN_SLAVE7_SP = 0x20 | 0x10 | 0b1110
SSPEN_MASTER = 0x20 | 0b1000
SSPADD_100KHZ = 99
GIE_PEIE = 0xC0
WAIT_LIMIT = 10_000_000


class StubMcu:
    """The smallest MCU the MSSP can live in (see module docstring)."""

    def __init__(self, firmware: Any = None) -> None:
        self.sched = ManualClock()
        self.regs = pic18f452_file()
        self.sfr: Any = self.regs.view
        self.firmware = firmware
        self.isr_entries: list[int] = []
        self._in_isr = False
        self.mssp: MSSP | None = None

    def _pending(self) -> bool:
        r = self.regs
        return bool(r["PIR1"].raw & r["PIE1"].raw and r["INTCON"].raw & GIE_PEIE == GIE_PEIE)

    def _service(self) -> None:
        while not self._in_isr and self.firmware is not None and self._pending():
            self._in_isr = True
            self.isr_entries.append(self.sched.now)
            try:
                self.firmware.isr(self)
            finally:
                self._in_isr = False

    def _run(self, target: int) -> None:
        self._service()
        while self.sched.next_cycle <= target:
            self.sched.fire_next()
            self._service()
        if target > self.sched.now:
            self.sched.run_until(target)

    def spend(self, cycles: int) -> None:
        self._run(self.sched.now + cycles)

    def run_until(self, cycle: int) -> None:
        self._run(max(cycle, self.sched.now))

    def wait_until(self, pred: Callable[[], object]) -> None:
        start = self.sched.now
        while not pred():
            nxt = self.sched.next_cycle
            if nxt == NEVER or nxt - start > WAIT_LIMIT:
                raise BusTimeoutError("wait_until: nothing pending")
            self._run(nxt)


def enable_slave(
    mcu: StubMcu, addr: int, *, gcen: bool = False, sen: bool = False, sp_ints: bool = False
) -> None:
    r = mcu.sfr
    r.SSPADD = addr << 1
    r.SSPCON2 = (0x80 if gcen else 0) | (0x01 if sen else 0)
    r.SSPCON1 = SSPEN_SLAVE7_SP if sp_ints else SSPEN_SLAVE7
    r.PIE1bits.SSPIE = 1
    r.INTCON = GIE_PEIE


class _DeviceEntryPoints:
    """The PIC18F452 device's firmware interface: the MSSP ISR is the high vector."""

    def init(self, mcu: Any) -> None: ...

    def isr_high(self, mcu: Any) -> None:
        self.isr(mcu)  # type: ignore[attr-defined]

    def isr_low(self, mcu: Any) -> None: ...

    def main_loop(self, mcu: Any) -> None: ...


@dataclass
class EchoSlave(_DeviceEntryPoints):
    """Stores what the master writes; a read sends the stored bytes back, in order.

    ``isr_cycles`` is the ISR's cost before it touches SSPBUF/CKP; ``read_sspbuf=False`` models a
    buggy ISR that never reads the received byte (so the next one overflows).
    """

    isr_cycles: int = 120
    read_sspbuf: bool = True
    rx: bytearray = field(default_factory=bytearray)
    tx_index: int = 0
    isr_count: int = 0

    def isr(self, mcu: StubMcu) -> None:
        r = mcu.sfr
        if not r.PIR1bits.SSPIF:
            return
        r.PIR1bits.SSPIF = 0
        self.isr_count += 1
        mcu.spend(self.isr_cycles)
        st = r.SSPSTATbits
        if st.R_W:  # slave transmit: address (D_A = 0) or master ACKed the previous byte
            if not st.D_A:
                _ = r.SSPBUF
                self.tx_index = 0
            out = self.rx[self.tx_index % len(self.rx)] if self.rx else 0xEE
            self.tx_index += 1
            r.SSPBUF = out
            r.SSPCON1bits.CKP = 1
        elif st.D_A and not st.BF:
            pass  # master NACK after the last read byte (AN734 state 5), or a NACKed byte
        elif st.BF and self.read_sspbuf:
            b = r.SSPBUF
            if st.D_A:
                self.rx.append(b)
            else:
                self.rx.clear()  # own address or general call: a new message
            if r.SSPCON2bits.SEN:
                r.SSPCON1bits.CKP = 1


@dataclass
class RegisterFileSlave(_DeviceEntryPoints):
    """16 byte registers: write [reg, d0, d1...] stores with auto-increment; a read returns
    registers from the pointer on. Costs ``isr_cycles`` per interrupt before touching SSPBUF."""

    isr_cycles: int = 80
    regs: bytearray = field(default_factory=lambda: bytearray(16))
    pointer: int = 0
    _expect_pointer: bool = False

    def isr(self, mcu: StubMcu) -> None:
        r = mcu.sfr
        if not r.PIR1bits.SSPIF:
            return
        r.PIR1bits.SSPIF = 0
        mcu.spend(self.isr_cycles)
        st = r.SSPSTATbits
        if st.R_W:
            if not st.D_A:
                _ = r.SSPBUF
            r.SSPBUF = self.regs[self.pointer]
            self.pointer = (self.pointer + 1) % len(self.regs)
            r.SSPCON1bits.CKP = 1
        elif st.BF:
            b = r.SSPBUF
            if not st.D_A:
                self._expect_pointer = True
            elif self._expect_pointer:
                self.pointer = b % len(self.regs)
                self._expect_pointer = False
            else:
                self.regs[self.pointer] = b
                self.pointer = (self.pointer + 1) % len(self.regs)


def rig(
    *slaves: tuple[int, Any], bus_hz: int = 100_000, tracer: Any = None, gcen: bool = False
) -> tuple[StubMcu, VirtualBus, list[StubMcu]]:
    """A master StubMcu with an MSSP in master mode and slave StubMcus on one virtual bus."""
    bus = open_bus("virtual://", timing=BusTiming(bus_hz), fosc_hz=FOSC, tracer=tracer)
    assert isinstance(bus, VirtualBus)
    master = StubMcu()
    master.mssp = MSSP(master.regs, master.sched, cpu=master, bus=bus)
    master.sfr.SSPADD = FOSC // (4 * bus_hz) - 1
    master.sfr.SSPCON1 = SSPEN_MASTER
    out = []
    for addr, fw in slaves:
        s = StubMcu(fw)
        s.mssp = MSSP(s.regs, s.sched, cpu=s)
        enable_slave(s, addr, gcen=gcen)
        bus.attach(s.mssp)
        out.append(s)
    return master, bus, out


class SfrMaster:
    """Master firmware that drives SSPCON2/SSPBUF bit by bit, waiting on SSPIF each step."""

    def __init__(self, mcu: StubMcu, gap: int = 0) -> None:
        self.mcu = mcu
        self.gap = gap  # firmware cycles between SSPIF and the next step
        self.r: Any = mcu.sfr

    def _wait(self) -> None:
        self.mcu.wait_until(lambda: self.r.PIR1bits.SSPIF)
        self.r.PIR1bits.SSPIF = 0
        if self.gap:
            self.mcu.spend(self.gap)

    def start(self) -> None:
        self.r.SSPCON2bits.SEN = 1
        self._wait()

    def restart(self) -> None:
        self.r.SSPCON2bits.RSEN = 1
        self._wait()

    def stop(self) -> None:
        self.r.SSPCON2bits.PEN = 1
        self._wait()

    def send(self, byte: int) -> bool:
        self.r.SSPBUF = byte
        self._wait()
        return not self.r.SSPCON2bits.ACKSTAT

    def recv(self, ack: bool) -> int:
        self.r.SSPCON2bits.RCEN = 1
        self._wait()
        b = self.r.SSPBUF
        self.r.SSPCON2bits.ACKDT = 0 if ack else 1
        self.r.SSPCON2bits.ACKEN = 1
        self._wait()
        return b
