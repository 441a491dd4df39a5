"""Scheduler: ordering, ties, cancellation, and advancing without a wall clock."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.clock import NEVER, ManualClock, Scheduler


def test_scheduler_run_until_fires_events_in_cycle_order_with_now_at_event() -> None:
    s = ManualClock()
    seen: list[tuple[str, int]] = []
    s.schedule(30, lambda: seen.append(("b", s.now)))
    s.schedule(10, lambda: seen.append(("a", s.now)))
    s.run_until(25)
    assert seen == [("a", 10)] and s.now == 25
    s.run_until(30)
    assert seen == [("a", 10), ("b", 30)]


def test_scheduler_same_cycle_ties_fire_in_insertion_order() -> None:
    s = ManualClock()
    seen: list[int] = []
    for i in range(5):
        s.schedule(7, lambda i=i: seen.append(i))
    s.advance(7)
    assert seen == [0, 1, 2, 3, 4]


def test_scheduler_cancel_prevents_firing_and_updates_next_cycle() -> None:
    s = ManualClock()
    seen: list[int] = []
    h = s.schedule(5, lambda: seen.append(5))
    s.schedule(9, lambda: seen.append(9))
    s.cancel(h)
    s.cancel(h)
    assert s.next_event_cycle() == 9
    s.run_until(100)
    assert seen == [9] and s.next_event_cycle() is None and s.next_cycle == NEVER


def test_scheduler_callback_scheduling_at_now_fires_in_same_run() -> None:
    s = ManualClock()
    seen: list[int] = []
    s.schedule(4, lambda: s.schedule(s.now, lambda: seen.append(s.now)))
    s.run_until(4)
    assert seen == [4]


def test_scheduler_past_cycle_raises_value_error() -> None:
    s = Scheduler(start=10)
    with pytest.raises(ValueError, match="past"):
        s.schedule(9, lambda: None)
    with pytest.raises(ValueError):
        s.run_until(5)


def test_scheduler_cycles_to_ns_at_10mhz_is_100ns_per_cycle() -> None:
    s = Scheduler()
    assert s.cycles_to_ns(100_000) == 10_000_000 and s.s_to_cycles(0.01) == 100_000


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(min_value=0, max_value=1000), max_size=30),
       st.integers(min_value=0, max_value=1000))
def test_scheduler_random_events_fire_sorted_and_only_when_due(
    cycles: list[int], stop: int
) -> None:
    s = ManualClock()
    fired: list[tuple[int, int]] = []
    for i, c in enumerate(cycles):
        s.schedule(c, lambda c=c, i=i: fired.append((c, i)))
    s.run_until(stop)
    assert fired == sorted((c, i) for i, c in enumerate(cycles) if c <= stop)
    assert s.pending_count() == sum(1 for c in cycles if c > stop)
