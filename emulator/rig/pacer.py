"""``--realtime`` pacing: hold each 10 ms tick to its wall-clock deadline and measure it.

The only place the rig reads the wall clock: it paces, it never decides anything virtual.
"""

from __future__ import annotations

import time
from array import array
from collections.abc import Callable
from typing import Any

#: A tick that starts more than this late (wall clock) is a deadline miss (half a tick).
MISS_LATE_S = 0.005
#: Sleep until this close to a deadline, then spin: sleep wakes up late by 50-100 us.
SPIN_S = 0.0005
#: How many misses summary.json lists by tick (the count itself is never capped).
MISSES_LISTED = 100


def _percentiles(values: array[float]) -> dict[str, float]:
    """p50/p99/max in ms (nearest rank, as summary.json always reported them)."""
    s = sorted(values)

    def pct(p: float) -> float:
        return s[min(len(s) - 1, int(p * len(s)))] * 1e3

    return {"p50": pct(0.5), "p99": pct(0.99), "max": s[-1] * 1e3}


class Pacer:
    """Hold tick k until ``t0 + k * period``; record how late each tick starts and how long
    each tick's work took.

    Deadlines are absolute, so lateness never accumulates into drift. Jitter is how late tick k
    starts after its deadline (0 when the emulation is ahead); a tick starting more than
    :data:`MISS_LATE_S` late is a deadline miss. The work of a tick runs from the end of one
    :meth:`wait` (or :meth:`start`) to the next call: it says how much of the period the rig
    uses, which is the margin a stall of the machine has to eat before a tick is missed.
    """

    def __init__(
        self,
        period_s: float,
        enabled: bool,
        *,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.period = period_s
        self.enabled = enabled
        self._clock = clock
        self._sleep = sleep
        self.t0 = 0.0
        self._resumed = 0.0
        self.jitter = array("d")  # 8 bytes a tick: an hour against hardware holds 2.9 MB
        self.work = array("d")
        self.misses = 0
        self.missed: list[tuple[int, float]] = []  # (tick, lateness in s), the first ones

    def start(self) -> None:
        self.t0 = self._resumed = self._clock()

    def wait(self, k: int) -> None:
        """Hold until tick k's deadline (tick k-1's work has just finished)."""
        if not self.enabled:
            return
        deadline = self.t0 + k * self.period
        now = self._clock()
        self.work.append(now - self._resumed)
        if deadline - now > SPIN_S:
            self._sleep(deadline - now - SPIN_S)
            now = self._clock()
        while now < deadline:
            now = self._clock()
        late = now - deadline
        if late > MISS_LATE_S:
            self.misses += 1
            if len(self.missed) < MISSES_LISTED:
                self.missed.append((k, late))
        self.jitter.append(late)
        self._resumed = now

    def summary(self) -> dict[str, Any]:
        if not self.enabled or not self.jitter:
            return {"enabled": self.enabled}
        return {
            "enabled": True,
            "ticks": len(self.jitter),
            "miss_threshold_ms": MISS_LATE_S * 1e3,
            "deadline_misses": self.misses,
            "jitter_ms": _percentiles(self.jitter),
            "tick_work_ms": _percentiles(self.work),
            "missed_ticks": [{"k": k, "late_ms": round(late * 1e3, 3)} for k, late in self.missed],
        }
