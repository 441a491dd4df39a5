"""Plant: tracking errors (10) by hand, the reference point (9), snapshot and determinism."""

from __future__ import annotations

import math

import pytest

from hostplant.params import SensorParams
from hostplant.plant import Plant

D20 = math.radians(20.0)

REQUIRED_KEYS = (
    "x y phi v omega x_w y_w x_r y_r phi_r omega_r e1 e2 e3 T1 T2 rpm_right rpm_left "
    "adc_linear adc_rotary"
).split()


@pytest.mark.parametrize(
    "phi0, expected",
    [
        # R − W = (0.01, 0.01) in every case (W = (0.27, 0.39), R = (0.28, 0.40), φ_r = 20°)
        (0.0, (0.01, 0.01, D20)),  # paper Table 1
        (math.pi / 2, (0.01, -0.01, D20 - math.pi / 2)),  # e1 = sin φ·dy, e2 = −sin φ·dx
        (math.pi, (-0.01, -0.01, D20 - math.pi)),
        (math.pi / 4, (0.01 * math.sqrt(2), 0.0, D20 - math.pi / 4)),  # W→R along the heading
    ],
)
def test_plant_errors_match_hand_computed_cases(
    phi0: float, expected: tuple[float, float, float]
) -> None:
    assert Plant(phi0=phi0).errors() == pytest.approx(expected, abs=1e-15)


def test_plant_errors_wrap_e3_past_pi() -> None:
    # φ = −170°: φ_r − φ = 190° wraps to −170°
    assert Plant(phi0=-math.radians(170)).errors()[2] == pytest.approx(-math.radians(170))


def test_plant_ideal_reference_moves_at_v_r_along_the_seam() -> None:
    p = Plant(v_r=0.0075)
    p.advance(10.0)
    ref = p.reference()
    assert ref.s_r == pytest.approx(0.075)
    assert (ref.x_r, ref.y_r) == pytest.approx(
        (0.28 + 0.075 * math.cos(D20), 0.40 + 0.075 * math.sin(D20)), abs=1e-12
    )
    assert ref.omega_r == 0.0
    p.advance(15.0)  # s_r = 0.1875: on the arc
    assert p.reference().omega_r == pytest.approx(0.0075 / 0.30)


def test_plant_ideal_reference_past_seam_end_continues_straight() -> None:
    p = Plant(v_r=0.1)
    p.advance(p.seam.length / 0.1 + 1.0)
    ref = p.reference()
    end = p.seam.pose(p.seam.length)
    assert ref.phi_r == pytest.approx(end[2])
    assert ref.omega_r == 0.0
    assert math.hypot(ref.x_r - end[0], ref.y_r - end[1]) == pytest.approx(0.1)


def test_plant_snapshot_has_required_float_keys() -> None:
    snap = Plant(actuator="dcmotor", sensor="touch").snapshot()
    assert list(snap)[: len(REQUIRED_KEYS)] == REQUIRED_KEYS
    assert all(isinstance(v, float) for v in snap.values())


def test_plant_snapshot_rpm_and_torques_agree_with_accessors() -> None:
    p = Plant()
    p.set_torques(0.4, 0.2)
    p.advance(0.2)
    snap = p.snapshot()
    w_r, w_l = p.wheel_speeds()
    assert snap["rpm_right"] == pytest.approx(w_r * 60 / (2 * math.pi))
    assert snap["rpm_left"] == pytest.approx(w_l * 60 / (2 * math.pi))
    assert (snap["T1"], snap["T2"]) == (0.4, 0.2)
    assert (snap["e1"], snap["e2"], snap["e3"]) == p.errors()


def _noisy_run(seed: int, *, log: bool) -> list[tuple[int, int, int]]:
    p = Plant(
        actuator="dcmotor", sensor="touch", sensor_params=SensorParams(noise_lsb=1.5), seed=seed
    )
    reads = []
    for k in range(50):
        p.set_duties(0.02 * math.sin(k), 0.02 * math.cos(k))
        p.advance(0.0049)
        if log:
            p.snapshot()  # an extra read at another time must not change the firmware's reads
        p.advance(0.0051)
        reads.append(p.adc_counts())
    return reads


def test_plant_same_seed_gives_same_numbers_and_logging_does_not_perturb() -> None:
    base = _noisy_run(3, log=False)
    assert _noisy_run(3, log=False) == base
    assert _noisy_run(3, log=True) == base
    assert _noisy_run(4, log=False) != base


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(dt=0.0), "dt"),
        (dict(v_r=-0.01), "v_r"),
        (dict(x_w0=math.nan), "x_w0"),
        (dict(seed=1.5), "seed"),
    ],
)
def test_plant_invalid_argument_raises_valueerror_naming_it(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        Plant(**kwargs)
