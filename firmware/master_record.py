"""The master's debug/trace port: one record per tick, and the per-link error counters.

Why plain Python objects and not SFRs: on the bench this is what a logic analyser on a spare port
or a UART log would give; the rig reads ``MasterFirmware.last_record`` (or drains
``take_records()``) after each tick. Nothing here feeds back into the control loop.
All quantities are SI (converted from the firmware's fixed-point variables by the law object);
law fields are NaN on a tick where the law did not run (stale or missing data, or a latched
fault), so a missing value can never be mistaken for a measured one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from protocol.frames import Status

NAN = math.nan


@dataclass
class LinkStats:
    """Error counters of one I2C peer (a servo slave, or the general-call latch).

    ``attempts`` counts every transaction started (retries included); ``nacks``, ``pec_errors``,
    ``frame_errors`` and ``timeouts`` count failed attempts by cause; ``retries`` the second
    attempts; ``faults`` the operations (a STATUS read, a COMMAND or LATCH write) that still
    failed after their retry.
    """

    attempts: int = 0
    retries: int = 0
    nacks: int = 0
    pec_errors: int = 0
    frame_errors: int = 0
    timeouts: int = 0
    faults: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class LawValues:
    """What one evaluation of the control law reports, SI (NaN when the law did not run)."""

    e1: float = NAN
    e2: float = NAN
    e3: float = NAN
    v: float = NAN
    omega: float = NAN
    v_d: float = NAN
    omega_d: float = NAN
    v_tilde: float = NAN
    omega_tilde: float = NAN
    beta1_hat: float = NAN
    beta2_hat: float = NAN
    u1: float = NAN
    u2: float = NAN
    T1: float = NAN
    T2: float = NAN
    v_d_dot: float = NAN
    omega_d_dot: float = NAN
    alpha1: float = NAN
    alpha2: float = NAN
    s_hat: float = NAN
    omega_r: float = NAN


#: Names of the SI fields a law output may carry (anything missing is recorded as NaN).
LAW_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(LawValues))


@dataclass(frozen=True, slots=True)
class TickRecord:
    """One 10 ms tick as the master saw and did it.

    ``start_cycle`` is the Timer0 ISR entry (overflow + interrupt latency); ``busy_cycles`` runs
    from there to the end of the tick's work in ``main_loop`` (I2C waits included: the driver
    blocks), so ``busy_cycles / 100_000`` is the tick's CPU load. ``T1_raw``/``T2_raw`` are the
    torques actually put on the wire (0 when zero torque was forced).
    """

    tick: int
    seq: int
    start_cycle: int
    end_cycle: int
    adc: tuple[int, ...]
    law: LawValues
    law_ran: bool
    T1_raw: int
    T2_raw: int
    enable: bool
    status_right: Status | None
    status_left: Status | None
    fault_right: bool
    fault_left: bool
    fault_latch: bool
    fault_adc: bool
    faulted: bool
    retries: int
    overruns: int

    @property
    def busy_cycles(self) -> int:
        return self.end_cycle - self.start_cycle
