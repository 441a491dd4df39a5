"""Encoder input of a slave PIC: an LS7083-class quadrature clock converter in x4 mode.

Why this wiring: the PIC18F452 has no quadrature decoder. The rig's LS7083 turns the A/B
quadrature signals into one UP pulse per count when the motor turns forward and one DOWN pulse per
count when it turns backward. UP drives T0CKI (Timer0 in counter mode, T0CS = 1), DOWN drives
T13CKI (Timer1, and Timer3 if it is also in external mode, TMRxCS = 1). The firmware's position is
``TMR0 - TMR1`` (modulo 2^16) and each timer's overflow flag still works.

``feed_counts(up, down)`` delivers pulses at the current cycle (all at once: the plant coupling
calls it at its own step, far coarser than the pulse spacing). ``feed_position(count)`` takes the
plant's cumulative x4 count and sends the difference since the last call (UP when it grew, DOWN
when it shrank; a reversal within one step shows up as the net difference only).
"""

from __future__ import annotations

from collections.abc import Callable

from emulator.pic18.timer0 import Timer0
from emulator.pic18.timer1 import Timer13


class EncoderInput:
    """Routes UP/DOWN pulses to the counter-mode timers."""

    def __init__(self, timer0: Timer0, timer1: Timer13, timer3: Timer13, *,
                 notify: Callable[[], None] | None = None) -> None:
        self._t0, self._t1, self._t3 = timer0, timer1, timer3
        self._notify = notify
        self._last: int | None = None
        self.up_total = 0
        self.down_total = 0

    def reset(self) -> None:
        self._last = None
        self.up_total = 0
        self.down_total = 0

    def feed_counts(self, up_edges: int, down_edges: int) -> None:
        """UP pulses to T0CKI and DOWN pulses to T13CKI, now."""
        if up_edges < 0 or down_edges < 0:
            raise ValueError(f"edges: ({up_edges}, {down_edges}) must be >= 0")
        self.up_total += up_edges
        self.down_total += down_edges
        self._t0.external_edges(up_edges)
        self._t1.external_edges(down_edges)
        self._t3.external_edges(down_edges)
        if self._notify is not None and (up_edges or down_edges):
            self._notify()  # an overflow flag may have been raised

    def feed_position(self, count: int) -> None:
        """Cumulative x4 count from the plant; the first call only sets the origin."""
        if self._last is None:
            self._last = count
            return
        delta = count - self._last
        self._last = count
        if delta > 0:
            self.feed_counts(delta, 0)
        elif delta < 0:
            self.feed_counts(0, -delta)
