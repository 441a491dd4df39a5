"""Integration: closed forms, the nonholonomic constraint, fourth-order convergence, timing."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from hostplant.dynamics import expm, wrap_angle
from hostplant.params import RobotParams
from hostplant.plant import Plant

ROBOT = RobotParams()


def _plant(**kw: float | str) -> Plant:
    return Plant(**kw)  # type: ignore[arg-type]


def test_expm_rotation_generator_gives_rotation_matrix() -> None:
    a = 3.0
    got = expm(np.array([[0.0, -a], [a, 0.0]]))
    want = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    assert np.allclose(got, want, atol=1e-14)


def test_expm_nilpotent_matches_truncated_series() -> None:
    m = np.array([[0.0, 2.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.0, 0.0]])
    assert np.allclose(expm(m), np.eye(3) + m + m @ m / 2, atol=1e-15)


@pytest.mark.parametrize(
    "angle, wrapped",
    [
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (math.radians(190), -math.radians(170)),
        (0.5, 0.5),
        (-0.5, -0.5),
    ],
)
def test_wrap_angle_maps_into_half_open_interval(angle: float, wrapped: float) -> None:
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)


def test_plant_initial_centre_is_welding_point_minus_torch() -> None:
    p = _plant(x_w0=0.27, y_w0=0.39, phi0=0.0)
    assert (p.state.x, p.state.y) == pytest.approx((0.27, 0.15))
    assert p.welding_point() == pytest.approx((0.27, 0.39))


def test_plant_straight_line_constant_torque_matches_closed_form() -> None:
    phi0, v0, T = 0.3, 0.02, 0.4
    p = _plant(phi0=phi0, v0=v0)
    x0, y0 = p.state.x, p.state.y
    p.set_torques(T, T)
    p.advance(1.5)
    a = ROBOT.b1 * 2 * T
    d = v0 * 1.5 + 0.5 * a * 1.5**2
    st = p.state
    assert (st.x, st.y, st.phi, st.v, st.omega) == pytest.approx(
        (x0 + d * math.cos(phi0), y0 + d * math.sin(phi0), phi0, v0 + a * 1.5, 0.0), abs=1e-12
    )
    assert st.theta1 == pytest.approx(d / ROBOT.r, abs=1e-10)
    assert st.theta2 == pytest.approx(d / ROBOT.r, abs=1e-10)


def test_plant_circular_motion_zero_torque_matches_closed_form() -> None:
    phi0, v, w, t = 0.2, 0.05, 0.4, 5.0
    p = _plant(phi0=phi0, v0=v, omega0=w)
    x0, y0 = p.state.x, p.state.y
    p.advance(t)
    radius = v / w
    cx, cy = x0 - radius * math.sin(phi0), y0 + radius * math.cos(phi0)
    phi = phi0 + w * t
    st = p.state
    assert (st.x, st.y, st.phi) == pytest.approx(
        (cx + radius * math.sin(phi), cy - radius * math.cos(phi), phi), abs=1e-11
    )
    speeds = ((v + ROBOT.b * w) / ROBOT.r, (v - ROBOT.b * w) / ROBOT.r)
    assert p.wheel_speeds() == pytest.approx(speeds)


@pytest.mark.parametrize("actuator", ["ideal", "dcmotor"])
def test_plant_run_keeps_nonholonomic_constraint(actuator: str) -> None:
    p = _plant(actuator=actuator, phi0=0.4)
    xs, ys, phis = [], [], []
    h = 1e-3
    for k in range(600):
        if k % 10 == 0:  # a varying, held input every 10 ms
            a, b = math.sin(k * 0.01), math.cos(k * 0.013)
            p.set_torques(a, b) if actuator == "ideal" else p.set_duties(0.05 * a, 0.05 * b)
        st = p.state
        xs.append(st.x), ys.append(st.y), phis.append(st.phi)
        p.advance(h)
    worst, vmax = 0.0, 1e-12
    for k in range(1, len(xs) - 1):
        dx, dy = (xs[k + 1] - xs[k - 1]) / (2 * h), (ys[k + 1] - ys[k - 1]) / (2 * h)
        worst = max(worst, abs(dy * math.cos(phis[k]) - dx * math.sin(phis[k])))
        vmax = max(vmax, math.hypot(dx, dy))
    assert vmax > 1e-3  # it did move
    assert worst < 1e-6 * vmax


def _final_position(actuator: str, dt: float) -> tuple[float, float]:
    p = _plant(actuator=actuator, dt=dt, v0=0.05)
    if actuator == "ideal":
        p.set_torques(1.0, -0.2)
    else:
        p.set_duties(0.3, -0.05)
    p.advance(2.0)
    return p.state.x, p.state.y


def test_plant_halving_dt_divides_position_error_by_sixteen() -> None:
    # ideal actuator: the dcmotor's errors are at round-off level already at 16 ms steps
    ref = _final_position("ideal", 0.0005)
    errs = []
    for dt in (0.1, 0.05, 0.025):
        x, y = _final_position("ideal", dt)
        errs.append(math.hypot(x - ref[0], y - ref[1]))
    ratios = [a / b for a, b in zip(errs, errs[1:], strict=False)]
    assert all(13.0 < r < 19.0 for r in ratios), (errs, ratios)


def test_plant_advance_partial_step_lands_on_exact_time_and_state() -> None:
    T = 0.3
    p = _plant(v0=0.01)
    p.set_torques(T, T)
    p.advance(0.0105)
    assert p.t == pytest.approx(0.0105, abs=1e-15)
    assert p.state.v == pytest.approx(0.01 + 2 * ROBOT.b1 * T * 0.0105, abs=1e-15)


def test_plant_advance_whole_multiple_takes_no_sliver_step() -> None:
    p = _plant()
    for _ in range(100):
        p.advance(0.01)
    assert p.t == pytest.approx(1.0, abs=1e-12)
    assert list(p._stepper._cache) == [p.dt]  # noqa: SLF001 - only full steps were taken


def test_plant_inputs_held_between_set_calls() -> None:
    p = _plant()
    p.set_torques(0.2, 0.1)
    p.advance(0.01)
    p.advance(0.01)
    assert p.state.v == pytest.approx(2 * 0.02 * ROBOT.b1 * 0.3 / 2)  # b1·(T1 + T2)·t
    assert p.state.omega == pytest.approx(ROBOT.b2 * 0.1 * 0.02)


def test_plant_negative_duration_raises_valueerror() -> None:
    with pytest.raises(ValueError, match="duration_s"):
        _plant().advance(-0.001)


def test_plant_rk4_step_costs_under_50_microseconds() -> None:
    p = _plant(actuator="dcmotor")
    p.set_duties(0.1, 0.1)
    start = time.perf_counter()
    p.advance(2.0)  # 2000 steps
    per_step = (time.perf_counter() - start) / 2000
    assert per_step < 50e-6, f"{per_step * 1e6:.1f} us per step"
