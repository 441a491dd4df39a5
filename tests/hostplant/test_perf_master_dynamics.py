"""The plant's fast stepping (rows written out, n steps in one call) gives the very same floats
as the general form: the loop over the rows and one step at a time with its own cos/sin."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hostplant.actuators import make_actuator
from hostplant.dynamics import (
    IDIST,
    IPHI,
    IV,
    N_STATES,
    Stepper,
    apply_rows,
    apply_rows_general,
)
from hostplant.params import MotorParams, RobotParams

FAST = settings(max_examples=100, deadline=None)
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


def _bits(values: list[float] | tuple[float, ...]) -> bytes:
    """Exact bit patterns (so -0.0 and 0.0 differ)."""
    return struct.pack(f"<{len(values)}d", *values)


def _stepper(actuator: str) -> Stepper:
    return Stepper(*make_actuator(actuator, RobotParams(), MotorParams()).matrices())


def _step_general(
    stepper: Stepper, z: list[float], x: float, y: float, u1: float, u2: float, h: float
) -> tuple[list[float], float, float]:
    """Stepper.step as first written: the loop over the rows, cos/sin of both ends each step."""
    rows = stepper.half_rows(h)
    zm = apply_rows_general(rows, z, u1, u2)
    z1 = apply_rows_general(rows, zm, u1, u2)
    v0, v1 = z[IV], z1[IV]
    p0, pm, p1 = z[IPHI], zm[IPHI], z1[IPHI]
    cm, sm = math.cos(pm), math.sin(pm)
    dist, c = z1[IDIST], h / 6.0
    z1[IDIST] = 0.0
    x += cm * dist + c * (v0 * (math.cos(p0) - cm) + v1 * (math.cos(p1) - cm))
    y += sm * dist + c * (v0 * (math.sin(p0) - sm) + v1 * (math.sin(p1) - sm))
    return z1, x, y


@FAST
@given(st.lists(st.tuples(*[finite] * 6), min_size=N_STATES, max_size=N_STATES),
       st.lists(finite, min_size=N_STATES, max_size=N_STATES), finite, finite)
def test_apply_rows_any_values_equals_general_loop_bit_for_bit(rows, z, u1, u2) -> None:
    rows = tuple(rows)
    assert _bits(apply_rows(rows, z, u1, u2)) == _bits(apply_rows_general(rows, z, u1, u2))


@pytest.mark.parametrize("actuator", ["ideal", "dcmotor"])
@pytest.mark.parametrize("h", [0.001, 0.00037])
def test_stepper_steps_n_equals_n_general_steps_bit_for_bit(actuator: str, h: float) -> None:
    stepper = _stepper(actuator)
    z0 = [0.01, -0.02, 0.3, -0.1, 0.4, 1.0, -2.0, 0.0]
    z, x, y = list(z0), 0.27, 0.15
    for k in range(40):  # inputs changing, as the slaves' schedules make them
        u1, u2 = 0.5 - 0.03 * k, -0.2 + 0.01 * k
        want = (list(z), x, y)
        for _ in range(7):
            want = _step_general(stepper, want[0], want[1], want[2], u1, u2, h)
        z, x, y = stepper.steps(z, x, y, u1, u2, h, 7)
        assert _bits([*z, x, y]) == _bits([*want[0], want[1], want[2]])


def test_stepper_step_equals_general_step_bit_for_bit() -> None:
    stepper = _stepper("dcmotor")
    z = [0.02, 0.01, -0.4, 0.2, -3.0, 5.0, 6.0, 0.0]
    got = stepper.step(list(z), 1.0, -1.0, 0.7, -0.7, 0.001)
    want = _step_general(stepper, list(z), 1.0, -1.0, 0.7, -0.7, 0.001)
    assert _bits([*got[0], got[1], got[2]]) == _bits([*want[0], want[1], want[2]])
