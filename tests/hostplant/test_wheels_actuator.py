"""The ``wheels`` actuator: the robot follows imposed wheel speeds (the rig against real boards)."""

from __future__ import annotations

import math

import pytest

from hostplant.errors import ActuatorModeError
from hostplant.params import RobotParams
from hostplant.plant import Plant


def test_plant_wheels_equal_speeds_drive_straight_at_r_omega() -> None:
    rb = RobotParams()
    p = Plant(actuator="wheels", robot=rb, phi0=0.0)
    x0, y0 = p.state.x, p.state.y
    p.set_wheel_speeds(0.5, 0.5)
    p.advance(2.0)
    st = p.state
    assert st.v == pytest.approx(rb.r * 0.5)
    assert st.omega == 0.0
    assert st.x - x0 == pytest.approx(2.0 * rb.r * 0.5, rel=1e-12)
    assert st.y == pytest.approx(y0, abs=1e-15)
    assert st.theta1 == pytest.approx(1.0) and st.theta2 == pytest.approx(1.0)


def test_plant_wheels_opposite_speeds_turn_on_the_spot() -> None:
    rb = RobotParams()
    p = Plant(actuator="wheels", robot=rb)
    x0, y0 = p.state.x, p.state.y
    p.set_wheel_speeds(0.2, -0.2)
    p.advance(1.0)
    st = p.state
    assert st.v == 0.0
    assert st.omega == pytest.approx(rb.r * 0.2 / rb.b)
    assert st.phi == pytest.approx(rb.r * 0.2 / rb.b)
    assert (st.x, st.y) == pytest.approx((x0, y0), abs=1e-15)


def test_plant_wheels_torques_are_not_known() -> None:
    p = Plant(actuator="wheels")
    p.set_wheel_speeds(0.1, 0.1)
    assert all(math.isnan(t) for t in p.applied_torques())


def test_plant_wheels_wrong_setter_names_the_right_one() -> None:
    with pytest.raises(ActuatorModeError, match="set_wheel_speeds"):
        Plant(actuator="wheels").set_torques(1.0, 1.0)
    with pytest.raises(ActuatorModeError, match="set_duties"):
        Plant(actuator="dcmotor").set_wheel_speeds(1.0, 1.0)


def test_plant_wheels_non_finite_speed_raises_value_error() -> None:
    with pytest.raises(ValueError, match="finite"):
        Plant(actuator="wheels").set_wheel_speeds(math.nan, 0.0)
