"""Sensors: ADC scale and clamp, noise reproducibility, encoders, touch geometry (eq. 33)."""

from __future__ import annotations

import math
import statistics

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hostplant.errors import ContactLostError
from hostplant.params import EncoderParams, MotorParams, PathSpec, Segment, SensorParams
from hostplant.plant import Plant
from hostplant.seam import Seam
from hostplant.sensors import AdcNoise, code_to_value, encoder_count, value_to_code, volts_to_code

SP = SensorParams()
LAT = SP.lateral_full_scale
ANG = SP.angle_full_scale


@pytest.mark.parametrize(
    "volts, code", [(0.0, 0), (5.0, 1023), (2.5, 512), (-0.3, 0), (5.7, 1023), (1.0, 205)]
)
def test_volts_to_code_rounds_half_up_and_clamps(volts: float, code: int) -> None:
    assert volts_to_code(volts, SP) == code


@pytest.mark.parametrize(
    "value, full_scale, code",
    [
        (-LAT, LAT, 0),
        (LAT, LAT, 1023),
        (0.0, LAT, 512),
        (0.04, LAT, 1023),
        (-0.04, LAT, 0),
        (ANG, ANG, 1023),
        (-ANG, ANG, 0),
        (math.radians(20), ANG, 580),
        (0.01, LAT, 716),
    ],
)
def test_value_to_code_maps_full_scale_onto_zero_to_five_volts(
    value: float, full_scale: float, code: int
) -> None:
    assert value_to_code(value, full_scale, SP) == code


@settings(max_examples=50, deadline=None)
@given(st.floats(min_value=-LAT, max_value=LAT))
def test_code_to_value_inverts_within_half_lsb(value: float) -> None:
    lsb = 2 * LAT / SP.adc_max  # ≈ 0.049 mm
    assert abs(code_to_value(value_to_code(value, LAT, SP), LAT, SP) - value) <= 0.5 * lsb + 1e-15


def test_adc_noise_same_seed_and_key_repeat_and_std_matches() -> None:
    noise = AdcNoise(seed=7, std_lsb=2.0)
    assert noise.sample(123) == AdcNoise(seed=7, std_lsb=2.0).sample(123)
    assert noise.sample(123) != AdcNoise(seed=8, std_lsb=2.0).sample(123)
    samples = [x for k in range(800) for x in noise.sample(k)]
    assert statistics.fmean(samples) == pytest.approx(0.0, abs=0.2)
    assert statistics.pstdev(samples) == pytest.approx(2.0, rel=0.1)


def test_adc_noise_zero_std_draws_nothing() -> None:
    assert AdcNoise(seed=1, std_lsb=0.0).sample(5) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "theta, count",
    [(2 * math.pi, 200_000), (math.pi, 100_000), (-1e-9, -1), (0.0, 0), (-2 * math.pi, -200_000)],
)
def test_encoder_count_is_floor_of_motor_angle_in_counts(theta: float, count: int) -> None:
    assert encoder_count(theta, MotorParams(), EncoderParams()) == count


def test_encoder_default_resolution_is_2000_per_motor_rev() -> None:
    assert EncoderParams().counts_per_motor_rev == 2000


def test_plant_encoder_counts_track_wheel_angles() -> None:
    p = Plant()
    p.set_torques(0.3, 0.1)
    p.advance(0.7)
    per_rad = 100 * 2000 / (2 * math.pi)
    st_ = p.state
    assert p.encoder_counts() == (
        math.floor(st_.theta1 * per_rad),
        math.floor(st_.theta2 * per_rad),
    )
    assert p.encoder_counts()[0] > p.encoder_counts()[1] > 0  # right wheel pushes harder


def test_plant_encoder_counts_straight_distance() -> None:
    p = Plant(v0=0.0075)  # coast straight at the welding speed for 10 ms
    p.advance(0.01)
    assert p.encoder_counts() == (47, 47)  # 0.075 mm / r = 1.5 mrad → 47.7 counts


def test_plant_ideal_adc_channels_carry_e2_e3_e1() -> None:
    assert Plant().adc_counts() == (716, 580, 716)  # e(0) = (10 mm, 10 mm, 20°)


def test_plant_adc_repeat_reads_at_one_time_agree_with_noise() -> None:
    p = Plant(sensor_params=SensorParams(noise_lsb=3.0), seed=4)
    first = p.adc_counts()
    assert p.adc_counts() == first
    p.advance(0.01)
    assert p.adc_counts() != first


def test_plant_touch_adc_channels_carry_ls_angle_and_midscale() -> None:
    p = Plant(sensor="touch")
    reading = p.touch_reading()
    e3 = p.errors()[2]
    assert p.adc_counts() == (
        value_to_code(reading.l_s - p.robot.l, LAT, SP),
        value_to_code(e3, ANG, SP),
        512,
    )


SEAMS = {
    "default": Seam(),
    "right": Seam(
        PathSpec(segments=(Segment("line", length=0.05), Segment("arc", radius=0.2, angle=-1.2)))
    ),
}


@settings(max_examples=40, deadline=None)
@given(
    name=st.sampled_from(sorted(SEAMS)),
    s0=st.floats(min_value=0.0, max_value=0.25),
    offset=st.floats(min_value=-0.015, max_value=0.015),
    e3=st.floats(min_value=-0.6, max_value=0.6),
)
def test_touch_geometry_reproduces_eq33(name: str, s0: float, offset: float, e3: float) -> None:
    seam = SEAMS[name]
    x, y, phi_r = seam.pose(s0)
    phi = phi_r - e3
    x_w, y_w = x - offset * math.sin(phi_r), y + offset * math.cos(phi_r)
    p = Plant(seam=seam, sensor="touch", x_w0=x_w, y_w0=y_w, phi0=phi)
    e1, e2, e3_m = p.errors()
    r_s, l_s, l = SP.r_s, p.touch_reading().l_s, p.robot.l
    assert e1 == pytest.approx(-r_s * math.sin(e3_m), abs=1e-12)
    assert e2 == pytest.approx((l_s - l) - r_s * (1 - math.cos(e3_m)), abs=1e-12)
    # and the contact is where it should be: roller centre on the sensor axis, R on the seam
    ref = p.reference()
    assert (ref.x_r, ref.y_r, ref.phi_r) == pytest.approx(seam.pose(ref.s_r), abs=1e-15)
    st_ = p.state
    o1 = (ref.x_r + r_s * math.sin(ref.phi_r) - st_.x, ref.y_r - r_s * math.cos(ref.phi_r) - st_.y)
    assert o1[0] * math.cos(phi) + o1[1] * math.sin(phi) == pytest.approx(0.0, abs=1e-10)
    assert -o1[0] * math.sin(phi) + o1[1] * math.cos(phi) == pytest.approx(l_s - r_s, abs=1e-10)


def test_touch_paper_initial_pose_gives_negative_e1() -> None:
    e1, e2, e3 = Plant(sensor="touch").errors()  # paper-notes item 9: e1 = −r_s·sin 20°
    assert e3 == pytest.approx(math.radians(20))
    assert e1 == pytest.approx(-0.03 * math.sin(math.radians(20)), abs=1e-12)


def test_touch_omega_r_matches_numerical_rate_on_the_arc() -> None:
    seam = Seam()
    x, y, phi_r = seam.pose(0.3)
    p = Plant(sensor="touch", x_w0=x, y_w0=y, phi0=phi_r - 0.1, v0=0.02, omega0=0.05)
    h = 1e-3
    before = p.reference()
    p.advance(h)
    mid = p.reference()
    p.advance(h)
    after = p.reference()
    assert mid.omega_r == pytest.approx((after.phi_r - before.phi_r) / (2 * h), rel=1e-5)
    assert mid.omega_r > 0.0


def test_touch_far_from_seam_raises_contact_lost() -> None:
    with pytest.raises(ContactLostError, match="touch sensor"):
        Plant(sensor="touch", phi0=math.pi)  # facing backwards: the roller cannot touch


def test_unknown_sensor_raises_valueerror_listing_choices() -> None:
    with pytest.raises(ValueError, match="ideal, touch"):
        Plant(sensor="laser")
