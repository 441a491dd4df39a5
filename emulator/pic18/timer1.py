"""Timer1 and Timer3: 16-bit timer/counters with a 1:1..1:8 prescaler (DS39564 ch. 11 and 13).

Why one module: the two are the same design on different SFRs (T1CON/TMR1x/PIR1.TMR1IF and
T3CON/TMR3x/PIR2.TMR3IF); both count T13CKI in external mode (TMRxCS = 1), which on this rig is
the encoder's DOWN line. Counts are computed lazily from the scheduler time; one event per
overflow sets TMRxIF.

Modelled: TMRxON, TMRxCS, TxCKPS, RD16 (RD16 = 1: reading TMRxL latches TMRxH into its buffer and
writing TMRxH only loads the buffer, transferred on the TMRxL write; RD16 = 0: two independent
8-bit accesses to the counter). Writes to TMRxH/TMRxL clear the prescaler.
Not modelled: the Timer1 oscillator (T1OSCEN raises), the external-input synchroniser
(TxSYNC is stored; edges count at once), the "first falling edge" rule, CCP special-event reset.
"""

from __future__ import annotations

from emulator.clock import EventHandle, Scheduler
from emulator.pic18.sfr import REG_MASK, SfrFile

_RD16, _CKPS_SHIFT, _CKPS_MASK, _CS, _ON = 1 << 7, 4, 0x03, 1 << 1, 1 << 0
_BYTE = 8
_TOP = 1 << 16


class Timer13:
    """Timer1 (``n=1``) or Timer3 (``n=3``)."""

    def __init__(self, regs: SfrFile, sched: Scheduler, *, n: int = 1) -> None:
        if n not in (1, 3):
            raise ValueError(f"n: {n} must be 1 or 3")
        self.n = n
        self._s = sched
        self._con = regs[f"T{n}CON"]
        self._h = regs[f"TMR{n}H"]
        self._pir = regs["PIR1" if n == 1 else "PIR2"]
        self._if_mask = regs.mask(self._pir.name, f"TMR{n}IF")
        regs.hook(f"TMR{n}L", read=self._read_low, write=self._write_low)
        regs.hook(f"TMR{n}H", read=self._read_high, write=self._write_high)
        regs.hook(f"T{n}CON", write=self._write_con)
        self._ovf: EventHandle | None = None
        self.reset()

    def reset(self) -> None:
        self._s.cancel(self._ovf)
        self._ovf = None
        self._value = 0
        self._base = self._s.now
        self._pre = 0
        self._decode(self._con.raw)

    def _decode(self, con: int) -> None:
        self._on = bool(con & _ON)
        self._external = bool(con & _CS)
        self._rd16 = bool(con & _RD16)
        self._ps = 1 << ((con >> _CKPS_SHIFT) & _CKPS_MASK)

    @property
    def prescale(self) -> int:
        return self._ps

    @property
    def running_on_clock(self) -> bool:
        return self._on and not self._external

    def count(self) -> int:
        if not self.running_on_clock:
            return self._value
        dt = self._s.now - self._base
        if dt <= 0:
            return self._value
        return (self._value + dt // self._ps) % _TOP

    def _fold(self) -> None:
        now = self._s.now
        if self.running_on_clock and now > self._base:
            dt = now - self._base
            self._value = (self._value + dt // self._ps) % _TOP
            self._base = now - dt % self._ps

    def _set(self, value: int) -> None:
        self._value = value % _TOP
        self._base = self._s.now
        self._pre = 0
        self._arm()

    def _arm(self) -> None:
        self._s.cancel(self._ovf)
        self._ovf = None
        if self.running_on_clock:
            self._ovf = self._s.schedule(self._base + self._ps * (_TOP - self._value),
                                         self._overflow)

    def _overflow(self) -> None:
        self._pir.raw |= self._if_mask
        self._value = 0
        self._base = self._s.now
        self._ovf = self._s.schedule(self._s.now + self._ps * _TOP, self._overflow)

    # -- SFR hooks ------------------------------------------------------------------------------
    def _write_con(self, old: int, new: int) -> None:
        self._fold()
        if (old ^ new) & (_ON | _CS | (_CKPS_MASK << _CKPS_SHIFT)):
            self._base = max(self._base, self._s.now)
            self._pre = 0
        self._decode(new)
        self._arm()

    def _read_low(self) -> int:
        v = self.count()
        if self._rd16:
            self._h.raw = v >> _BYTE
        return v & REG_MASK

    def _read_high(self) -> int:
        return self._h.raw if self._rd16 else self.count() >> _BYTE

    def _write_low(self, old: int, new: int) -> None:
        high = self._h.raw if self._rd16 else self.count() >> _BYTE
        self._set((high << _BYTE) | new)

    def _write_high(self, old: int, new: int) -> None:
        if not self._rd16:
            self._set((new << _BYTE) | (self.count() & REG_MASK))

    # -- external clock (T13CKI) ----------------------------------------------------------------
    def external_edges(self, n: int) -> int:
        """Deliver ``n`` T13CKI pulses now; returns the counter increments they made."""
        if n < 0:
            raise ValueError(f"n: {n} must be >= 0")
        if not (self._on and self._external) or n == 0:
            return 0
        self._pre += n
        incs, self._pre = divmod(self._pre, self._ps)
        total = self._value + incs
        if total >= _TOP:
            self._pir.raw |= self._if_mask
        self._value = total % _TOP
        return incs
