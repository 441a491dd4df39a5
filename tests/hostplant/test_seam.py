"""Seam geometry: closed-form poses, arclength parametrisation, continuity, extensions."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hostplant.params import PathSpec, Segment
from hostplant.seam import Seam

DEFAULT = Seam(PathSpec())
H20 = math.radians(20.0)
ARC_R = 0.30


def test_seam_default_length_is_line_plus_quarter_arc() -> None:
    assert DEFAULT.length == pytest.approx(0.15 + ARC_R * math.pi / 2, rel=1e-15)


def test_seam_start_pose_is_the_spec_start() -> None:
    assert DEFAULT.pose(0.0) == pytest.approx((0.28, 0.40, H20))


def test_seam_line_end_matches_closed_form() -> None:
    x, y, phi = DEFAULT.pose(0.15)
    assert (x, y, phi) == pytest.approx(
        (0.28 + 0.15 * math.cos(H20), 0.40 + 0.15 * math.sin(H20), H20), abs=1e-15
    )


def test_seam_arc_end_matches_closed_form() -> None:
    x1, y1 = 0.28 + 0.15 * math.cos(H20), 0.40 + 0.15 * math.sin(H20)
    cx, cy = x1 - ARC_R * math.sin(H20), y1 + ARC_R * math.cos(H20)  # centre on the left normal
    end = H20 + math.pi / 2
    x, y, phi = DEFAULT.pose(DEFAULT.length)
    assert (x, y, phi) == pytest.approx(
        (cx + ARC_R * math.sin(end), cy - ARC_R * math.cos(end), end), abs=1e-14
    )


def test_seam_arc_points_lie_on_the_circle() -> None:
    x1, y1 = 0.28 + 0.15 * math.cos(H20), 0.40 + 0.15 * math.sin(H20)
    cx, cy = x1 - ARC_R * math.sin(H20), y1 + ARC_R * math.cos(H20)
    for k in range(1, 10):
        x, y, _ = DEFAULT.pose(0.15 + k * 0.04)
        assert math.hypot(x - cx, y - cy) == pytest.approx(ARC_R, abs=1e-14)


def test_seam_curvature_per_segment_left_turn_positive() -> None:
    assert DEFAULT.curvature(0.1) == 0.0
    assert DEFAULT.curvature(0.2) == pytest.approx(1.0 / ARC_R)
    right = Seam(PathSpec(segments=(Segment("arc", radius=0.5, angle=-1.0),)))
    assert right.curvature(0.1) == pytest.approx(-2.0)
    assert right.pose(0.5)[2] == pytest.approx(H20 - 1.0)


def test_seam_junction_is_tangent_continuous() -> None:
    eps = 1e-9
    for s_j in (*DEFAULT.segment_starts[1:], DEFAULT.length):
        before, after = DEFAULT.pose(s_j - eps), DEFAULT.pose(s_j + eps)
        assert before == pytest.approx(after, abs=5e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=-0.2, max_value=0.8))
def test_seam_pose_derivative_is_unit_tangent_and_heading_rate_is_curvature(s: float) -> None:
    h = 1e-6
    xa, ya, pa = DEFAULT.pose(s - h)
    xb, yb, pb = DEFAULT.pose(s + h)
    _, _, phi = DEFAULT.pose(s)
    dx, dy = (xb - xa) / (2 * h), (yb - ya) / (2 * h)
    assert math.hypot(dx, dy) == pytest.approx(1.0, abs=1e-6)  # arclength parametrisation
    assert (dx, dy) == pytest.approx(DEFAULT.tangent(s), abs=1e-6)
    if all(abs(s - j) > 2 * h for j in (0.0, 0.15, DEFAULT.length)):
        assert (pb - pa) / (2 * h) == pytest.approx(DEFAULT.curvature(s), abs=1e-6)
    assert phi == pytest.approx(0.5 * (pa + pb), abs=1e-5)  # heading continuous


def test_seam_beyond_end_extends_along_final_tangent() -> None:
    xe, ye, pe = DEFAULT.pose(DEFAULT.length)
    x, y, phi = DEFAULT.pose(DEFAULT.length + 0.05)
    assert (x, y, phi) == pytest.approx((xe + 0.05 * math.cos(pe), ye + 0.05 * math.sin(pe), pe))
    assert DEFAULT.curvature(DEFAULT.length + 0.05) == 0.0


def test_seam_before_start_extends_along_initial_tangent() -> None:
    x, y, phi = DEFAULT.pose(-0.02)
    expected = (0.28 - 0.02 * math.cos(H20), 0.40 - 0.02 * math.sin(H20), H20)
    assert (x, y, phi) == pytest.approx(expected)


def test_seam_closest_finds_the_foot_of_a_perpendicular() -> None:
    x, y, phi = DEFAULT.pose(0.3)
    nx, ny = -math.sin(phi), math.cos(phi)
    assert DEFAULT.closest(x + 0.01 * nx, y + 0.01 * ny) == pytest.approx(0.3, abs=1e-7)


@pytest.mark.parametrize(
    "segment, field",
    [
        (dict(kind="line", length=0.0), "length"),
        (dict(kind="arc", radius=-0.1, angle=1.0), "radius"),
        (dict(kind="arc", radius=0.1, angle=0.0), "angle"),
        (dict(kind="spline", length=1.0), "kind"),
    ],
)
def test_segment_invalid_field_raises_valueerror_naming_it(segment: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Segment(**segment)


def test_pathspec_empty_segments_raises_valueerror() -> None:
    with pytest.raises(ValueError, match="segments"):
        PathSpec(segments=())
