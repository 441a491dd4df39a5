"""The float64 twin of the slave's servo law (firmware/servo.py)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.servo import torque_to_duty, wheel_speed_from_counts
from hostplant.params import EncoderParams, MotorParams

M = MotorParams()
finite = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)


def test_torque_to_duty_at_standstill_is_resistive_drop_over_supply() -> None:
    # R*T/(Kt*N)/V = 3 * 1 / (0.04 * 100) / 24
    assert torque_to_duty(1.0, 0.0, M) == pytest.approx(3.0 / 4.0 / 24.0)


def test_torque_to_duty_stall_torque_needs_full_duty() -> None:
    assert torque_to_duty(M.stall_torque, 0.0, M) == pytest.approx(1.0)


def test_torque_to_duty_no_load_speed_with_zero_torque_needs_full_duty() -> None:
    assert torque_to_duty(0.0, M.no_load_wheel_speed, M) == pytest.approx(1.0)


def test_torque_to_duty_beyond_the_supply_clamps_to_one() -> None:
    assert torque_to_duty(100.0, 10.0, M) == 1.0
    assert torque_to_duty(-100.0, -10.0, M) == -1.0


@settings(max_examples=50, deadline=None)
@given(finite, finite)
def test_torque_to_duty_any_input_is_odd_and_bounded(t: float, w: float) -> None:
    d = torque_to_duty(t, w, M)
    assert -1.0 <= d <= 1.0
    assert torque_to_duty(-t, -w, M) == -d


def test_torque_to_duty_inverts_the_plant_motor_line() -> None:
    # hostplant: i = (d V - Ke N w)/R, T = N Kt i (friction aside) -> the torque asked for.
    t, w = 2.0, 1.5
    d = torque_to_duty(t, w, M)
    i = (d * M.supply_voltage - M.ke * M.gear_ratio * w) / M.resistance
    assert M.gear_ratio * M.kt * i == pytest.approx(t)


def test_wheel_speed_from_counts_one_wheel_rev_per_second() -> None:
    e = EncoderParams()
    per_rev = e.counts_per_motor_rev * M.gear_ratio  # 200 000 counts per wheel revolution
    assert wheel_speed_from_counts(per_rev // 100, 0.01, M, e) == pytest.approx(2 * math.pi)
