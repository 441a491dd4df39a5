"""Real-time scheduling for ``--realtime``: a fixed-priority policy and locked memory.

Why: under the default time-sharing policy any other process on the rig's CPU (a compiler, a
test run, a shell) can hold it for several milliseconds, and a page fault on a swapped-out or
not-yet-touched page costs as much again; either makes a 10 ms tick start late. ``SCHED_FIFO``
at a low real-time priority puts the rig ahead of every ordinary process, and ``mlockall`` keeps
its pages resident. Children started while the policy is on inherit it (Linux keeps the policy
across fork and exec); :func:`prepare_realtime_child` lets a child lock its own memory, which is
not inherited, and pause its cyclic garbage collector.

The collector: a full collection took 9-12 ms here even after ``gc.freeze()`` (one per minute
or so), a missed tick by itself. The rig makes almost no reference cycles (33 cyclic objects
in 2000 ticks, measured with ``gc.callbacks``), so during a paced run the automatic collector is
off (:func:`paused_collector`) and reference counting frees everything else as usual.

Neither needs to succeed: without the privilege (root or CAP_SYS_NICE, or an RLIMIT_RTPRIO) the
rig runs at the normal policy and ``summary.json`` says so. Nothing virtual depends on it: the
scheduling only changes *when* work runs on the wall clock, never what it computes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

#: Low on the 1..99 scale: above every SCHED_OTHER process, below the kernel's own RT threads
#: (watchdogs, migration, IRQ threads run at 50 and up).
RT_PRIORITY = 10
_MCL_CURRENT = 1
_MCL_FUTURE = 2
_RT_POLICIES = frozenset(
    p for p in (getattr(os, "SCHED_FIFO", None), getattr(os, "SCHED_RR", None)) if p is not None
)


@dataclass(frozen=True, slots=True)
class Scheduling:
    """What :func:`realtime_scheduling` obtained, as reported in summary.json."""

    policy: str  #: "SCHED_FIFO" or "SCHED_OTHER" (not permitted / not Linux)
    priority: int
    memory_locked: bool
    note: str = ""

    def as_dict(self) -> dict[str, str | int | bool]:
        out: dict[str, str | int | bool] = {
            "policy": self.policy,
            "priority": self.priority,
            "memory_locked": self.memory_locked,
        }
        if self.note:
            out["note"] = self.note
        return out


def _libc() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    except OSError:
        return None


def _mlockall() -> bool:
    libc = _libc()
    if libc is None or not hasattr(libc, "mlockall"):
        return False
    return bool(libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0)


def _munlockall() -> None:
    libc = _libc()
    if libc is not None and hasattr(libc, "munlockall"):
        libc.munlockall()


def in_realtime_policy() -> bool:
    """True when this process runs under a real-time policy (e.g. inherited from the conductor)."""
    getter = getattr(os, "sched_getscheduler", None)
    if getter is None:
        return False
    try:
        return getter(0) in _RT_POLICIES
    except OSError:
        return False


def prepare_realtime_child() -> bool:
    """In a child that inherited a real-time policy: lock its pages (not inherited) and turn the
    automatic cyclic collector off for the rest of its life (it ends with the run). False, and
    nothing touched, under a normal policy."""
    if not in_realtime_policy():
        return False
    gc.disable()
    return _mlockall()


@contextmanager
def paused_collector(enabled: bool = True) -> Iterator[None]:
    """The automatic cyclic collector off for the block (when ``enabled``), as it was after."""
    was = gc.isenabled()
    if enabled:
        gc.disable()
    try:
        yield
    finally:
        if enabled and was:
            gc.enable()


@contextmanager
def realtime_scheduling(enabled: bool = True) -> Iterator[Scheduling | None]:
    """Run the block under SCHED_FIFO with locked memory when permitted; restore afterwards.

    Yields None when ``enabled`` is false (nothing is touched), else what was obtained.
    """
    if not enabled:
        yield None
        return
    setter = getattr(os, "sched_setscheduler", None)
    before: tuple[int, int] | None = None
    policy, priority, note = "SCHED_OTHER", 0, ""
    if setter is None or not hasattr(os, "SCHED_FIFO"):
        note = "no real-time scheduling on this platform"
    else:
        try:
            before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            setter(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
            policy, priority = "SCHED_FIFO", RT_PRIORITY
        except OSError as exc:
            before = None
            note = f"SCHED_FIFO not permitted ({exc.strerror or exc}); normal policy"
    locked = _mlockall()
    try:
        yield Scheduling(policy, priority, locked, note)
    finally:
        if locked:
            _munlockall()
        if before is not None and setter is not None:
            try:
                setter(0, before[0], os.sched_param(before[1]))
            except OSError:
                pass
