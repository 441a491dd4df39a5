"""Actuators: ideal pass-through, DC-motor steady state on the torque-speed line, stiff currents."""

from __future__ import annotations

import math

import pytest

from hostplant.errors import ActuatorModeError
from hostplant.params import MotorParams, RobotParams
from hostplant.plant import Plant

ROBOT = RobotParams()
MOTOR = MotorParams()


def _motor_rhs(s: list[float], d1: float, d2: float, mp: MotorParams) -> list[float]:
    """The issue's equations written out independently: s = (v, ω, i1, i2, θ1, θ2)."""
    v, w, i1, i2, _, _ = s
    w1, w2 = (v + ROBOT.b * w) / ROBOT.r, (v - ROBOT.b * w) / ROBOT.r
    n = mp.gear_ratio
    T1 = n * mp.kt * i1 - mp.friction * w1
    T2 = n * mp.kt * i2 - mp.friction * w2
    return [
        ROBOT.b1 * (T1 + T2),
        ROBOT.b2 * (T1 - T2),
        (d1 * mp.supply_voltage - mp.resistance * i1 - mp.ke * n * w1) / mp.inductance,
        (d2 * mp.supply_voltage - mp.resistance * i2 - mp.ke * n * w2) / mp.inductance,
        w1,
        w2,
    ]


def _line_speed(duty: float) -> float:
    """No-load wheel speed where N·Kt·(dV − Ke·N·ω)/R meets the friction f·ω."""
    mp, n = MOTOR, MOTOR.gear_ratio
    damping = mp.resistance * mp.friction + mp.kt * mp.ke * n**2
    return n * mp.kt * duty * mp.supply_voltage / damping


def test_ideal_applied_torque_equals_commanded() -> None:
    p = Plant(actuator="ideal")
    p.set_torques(1.25, -0.5)
    p.advance(0.05)
    assert p.applied_torques() == (1.25, -0.5)


def test_motor_defaults_stall_torque_comfortably_exceeds_five_newton_metres() -> None:
    assert MOTOR.stall_torque >= 3 * 5.0
    assert MOTOR.no_load_wheel_speed * ROBOT.r > 10 * 0.0075  # far above the welding speed


@pytest.mark.parametrize("duty", [0.05, 0.3, -0.2, 1.0])
def test_dcmotor_steady_state_lies_on_torque_speed_line(duty: float) -> None:
    p = Plant(actuator="dcmotor")
    p.set_duties(duty, duty)
    p.advance(1.0)  # ≫ the ~20 ms mechanical time constant
    w_r, w_l = p.wheel_speeds()
    mp = MOTOR
    n = mp.gear_ratio
    # no load: motor torque N·Kt·(dV − Ke·N·ω)/R balances friction f·ω
    w_ss = _line_speed(duty)
    assert w_r == pytest.approx(w_ss, rel=1e-9)
    assert w_l == pytest.approx(w_ss, rel=1e-9)
    i1 = p.state.i1
    assert n * mp.kt * i1 == pytest.approx(
        n * mp.kt * (duty * mp.supply_voltage - mp.ke * n * w_r) / mp.resistance, rel=1e-9
    )
    assert p.applied_torques()[0] == pytest.approx(0.0, abs=1e-9)


def test_dcmotor_opposite_duties_spin_in_place_at_line_speed() -> None:
    p = Plant(actuator="dcmotor")
    p.set_duties(0.2, -0.2)
    p.advance(3.0)  # the turning mode is slower (larger effective inertia)
    w_ss = _line_speed(0.2)
    assert p.wheel_speeds() == pytest.approx((w_ss, -w_ss), rel=1e-9)
    assert p.state.v == pytest.approx(0.0, abs=1e-12)


def test_dcmotor_exact_drive_matches_fine_independent_rk4() -> None:
    d1, d2, h, n_steps = 0.4, 0.1, 2e-6, 10_000  # 20 ms of the transient
    s = [0.0] * 6
    for _ in range(n_steps):
        k1 = _motor_rhs(s, d1, d2, MOTOR)
        k2 = _motor_rhs([a + 0.5 * h * b for a, b in zip(s, k1, strict=True)], d1, d2, MOTOR)
        k3 = _motor_rhs([a + 0.5 * h * b for a, b in zip(s, k2, strict=True)], d1, d2, MOTOR)
        k4 = _motor_rhs([a + h * b for a, b in zip(s, k3, strict=True)], d1, d2, MOTOR)
        s = [
            a + h / 6 * (p + 2 * q + 2 * r + w)
            for a, p, q, r, w in zip(s, k1, k2, k3, k4, strict=True)
        ]
    p = Plant(actuator="dcmotor")
    p.set_duties(d1, d2)
    p.advance(n_steps * h)
    st = p.state
    got = (st.v, st.omega, st.i1, st.i2, st.theta1, st.theta2)
    assert got == pytest.approx(s, rel=1e-8, abs=1e-12)


def test_dcmotor_short_time_constant_is_stable_and_matches_resistive_limit() -> None:
    fast = MotorParams(inductance=1e-7)  # L/R = 25 ns, 40 000 times shorter than dt
    resistive = MotorParams(inductance=0.0)
    runs = []
    for mp in (fast, resistive):
        p = Plant(actuator="dcmotor", motor=mp)
        p.set_duties(0.25, 0.15)
        p.advance(0.5)
        runs.append((p.state.v, p.state.omega, p.state.i1, p.state.i2, *p.applied_torques()))
    assert all(math.isfinite(x) for x in runs[0])
    assert runs[0][:2] == pytest.approx(runs[1][:2], rel=1e-6)  # v, ω
    assert runs[0][2:] == pytest.approx(runs[1][2:], abs=1e-6)  # currents (A), torques (N·m)


def _duty_stepped_run(dt: float) -> tuple[float, ...]:
    p = Plant(actuator="dcmotor", dt=dt)
    for k in range(30):  # a new duty every 10 ms excites the 0.25 ms current transient each time
        p.set_duties(0.3 * math.sin(0.7 * k), 0.2 * math.cos(0.4 * k))
        p.advance(0.01)
    st = p.state
    return st.x, st.y, st.phi, st.v, st.i1


def test_dcmotor_one_millisecond_step_is_accurate_for_default_motor() -> None:
    coarse, fine = _duty_stepped_run(1e-3), _duty_stepped_run(5e-5)
    assert coarse[:2] == pytest.approx(fine[:2], abs=1e-10)  # position, m (plain Simpson: 2.5e-8)
    assert coarse[2:] == pytest.approx(fine[2:], rel=1e-9)


def test_dcmotor_can_deliver_five_newton_metres_in_initial_transient() -> None:
    mp, n = MOTOR, MOTOR.gear_ratio
    p = Plant(actuator="dcmotor")
    for _ in range(8):  # back-EMF-compensated torque servo, updated every 0.25 ms
        w_r, w_l = p.wheel_speeds()
        duties = [
            (mp.resistance * 5.0 / (mp.kt * n) + mp.ke * n * w) / mp.supply_voltage
            for w in (w_r, w_l)
        ]
        p.set_duties(*duties)
        p.advance(0.00025)
    assert max(duties) < 0.5  # half the supply is enough
    assert p.applied_torques() == pytest.approx((5.0, 5.0), rel=0.05)


def test_dcmotor_duty_is_clamped_to_unit_range() -> None:
    p = Plant(actuator="dcmotor")
    p.set_duties(1.7, -3.0)
    assert p.inputs == (1.0, -1.0)


def test_set_torques_on_dcmotor_raises_actuator_mode_error() -> None:
    with pytest.raises(ActuatorModeError, match="set_duties"):
        Plant(actuator="dcmotor").set_torques(1.0, 1.0)


def test_set_duties_on_ideal_raises_actuator_mode_error() -> None:
    with pytest.raises(ActuatorModeError, match="set_torques"):
        Plant(actuator="ideal").set_duties(0.1, 0.1)


def test_unknown_actuator_raises_valueerror_listing_choices() -> None:
    with pytest.raises(ValueError, match="ideal, dcmotor"):
        Plant(actuator="stepper")
