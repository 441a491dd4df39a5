"""Timer2: 8-bit timer with prescaler, PR2 period match and postscaler (DS39564 chapter 12).

Why it matters: Timer2 is the PWM time base of both CCP modules. A 20 kHz PWM period would be
thousands of events per tick, so the count is computed lazily and TMR2IF gets one event only
while the flag is clear (firmware clearing PIR1.TMR2IF re-arms it).

Modelled: TMR2ON, T2CKPS (1:1, 1:4, 1:16), TOUTPS (1:1..1:16), PR2; TMR2 counts 0..PR2 and resets
on the increment after the match (a preload above PR2 counts up through 0xFF first); each reset is
a match for the postscaler; writes to TMR2 or T2CON clear the prescaler and postscaler.
Not modelled: the MSSP SPI clock output (TMR2/2).
"""

from __future__ import annotations

from emulator.clock import EventHandle, Scheduler
from emulator.pic18.sfr import REG_MASK, SfrFile

_ON, _CKPS_MASK, _OUTPS_SHIFT, _OUTPS_MASK = 1 << 2, 0x03, 3, 0x0F
_PRESCALE = (1, 4, 16, 16)


class Timer2:
    """Timer2 state; T2CON/TMR2/PR2 are its interface."""

    def __init__(self, regs: SfrFile, sched: Scheduler) -> None:
        self._s = sched
        self._con = regs["T2CON"]
        self._pr2 = regs["PR2"]
        self._pir1 = regs["PIR1"]
        self._if_mask = regs.mask("PIR1", "TMR2IF")
        regs.hook("TMR2", read=self.count, write=self._write_tmr)
        regs.hook("T2CON", write=self._write_con)
        regs.hook("PR2", write=self._write_pr2)
        regs.hook("PIR1", write=self._write_pir1, changed=self._if_mask)  # TMR2IF cleared
        self._evt: EventHandle | None = None
        self.reset()

    def reset(self) -> None:
        self._s.cancel(self._evt)
        self._evt = None
        self._value = 0
        self._post = 0  # matches since the postscaler last rolled over
        self._base = self._s.now
        self._decode(self._con.raw)

    def _decode(self, con: int) -> None:
        self._on = bool(con & _ON)
        self._ps = _PRESCALE[con & _CKPS_MASK]
        self._postscale = ((con >> _OUTPS_SHIFT) & _OUTPS_MASK) + 1

    @property
    def on(self) -> bool:
        return self._on

    @property
    def prescale(self) -> int:
        return self._ps

    @property
    def postscale(self) -> int:
        return self._postscale

    def period_cycles(self) -> int:
        """One PR2 period in instruction cycles: (PR2 + 1) * prescale (= (PR2+1)*4*Tosc*ps)."""
        return (self._pr2.raw + 1) * self._ps

    # -- lazy counting --------------------------------------------------------------------------
    def _first_match(self) -> int:
        """Increments from the base value to the first reset (match with PR2, then +1)."""
        return ((self._pr2.raw - self._value) & REG_MASK) + 1

    def _advance(self, n: int) -> tuple[int, int]:
        """(value, matches) after ``n`` increments from the base."""
        m1 = self._first_match()
        if n < m1:
            return (self._value + n) & REG_MASK, 0
        period = self._pr2.raw + 1
        k = n - m1
        return k % period, 1 + k // period

    def _increments(self) -> int:
        dt = self._s.now - self._base
        return dt // self._ps if self._on and dt > 0 else 0

    def count(self) -> int:
        return self._advance(self._increments())[0]

    def _fold(self) -> None:
        n = self._increments()
        if n:
            self._value, matches = self._advance(n)
            self._post = (self._post + matches) % self._postscale
            self._base += n * self._ps

    def _restart(self) -> None:
        """Prescaler and postscaler cleared (TMR2/T2CON write)."""
        self._base = self._s.now
        self._post = 0

    def _arm(self) -> None:
        self._s.cancel(self._evt)
        self._evt = None
        if not self._on or self._pir1.raw & self._if_mask:
            return
        need = self._postscale - self._post
        n = self._first_match() + (need - 1) * (self._pr2.raw + 1)
        self._evt = self._s.schedule(self._base + n * self._ps, self._flag)

    def _flag(self) -> None:
        self._evt = None
        self._fold()
        self._pir1.raw |= self._if_mask

    # -- SFR hooks ------------------------------------------------------------------------------
    def _write_tmr(self, old: int, new: int) -> None:
        self._fold()
        self._value = new
        self._restart()
        self._arm()

    def _write_con(self, old: int, new: int) -> None:
        self._fold()
        self._decode(new)
        self._restart()
        self._arm()

    def _write_pr2(self, old: int, new: int) -> None:
        self._pr2.raw = old
        self._fold()
        self._pr2.raw = new
        self._arm()

    def _write_pir1(self, old: int, new: int) -> None:
        if old & self._if_mask and not new & self._if_mask:
            self._fold()
            self._arm()
