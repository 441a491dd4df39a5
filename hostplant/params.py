"""Parameter records of the plant, in SI units, with the defaults of docs/plant.md.

They are frozen values so a scenario can be logged, compared and reused; each validates itself on
construction and names the offending field in its ``ValueError`` (the emulator's config loader
turns that into a ``ConfigError``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

SegmentKind = Literal["line", "arc"]


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class RobotParams:
    """Rigid-body parameters of paper eq. (4); the defaults give b1 = b2 = 0.5."""

    r: float = 0.05  #: wheel radius, m
    m: float = 40.0  #: mass, kg
    I: float = 10.0  #: moment of inertia about the centre C, kg·m²
    b: float = 0.25  #: half-track (centre to each wheel), m
    l: float = 0.24  #: torch length (centre C to welding point W, along the left normal), m

    def __post_init__(self) -> None:
        for name in ("r", "m", "I", "b"):
            _positive(name, getattr(self, name))
        if not math.isfinite(self.l):
            raise ValueError(f"l: must be finite, got {self.l!r}")

    @property
    def b1(self) -> float:
        """1/(r·m): linear acceleration per unit u1 = T1 + T2."""
        return 1.0 / (self.r * self.m)

    @property
    def b2(self) -> float:
        """b/(r·I): angular acceleration per unit u2 = T1 − T2."""
        return self.b / (self.r * self.I)


@dataclass(frozen=True, slots=True)
class MotorParams:
    """One brushed DC gearmotor per wheel (both wheels identical), referred as documented.

    Defaults: a 24 V, 1:100 gearmotor; stall current 8 A, stall torque at the wheel N·Kt·V/R =
    32 N·m (twice the ≈16 N·m the default controller asks in its first tick), no-load wheel speed
    V/(Ke·N) = 6 rad/s (0.3 m/s robot speed), electrical time constant L/R = 0.25 ms.
    """

    resistance: float = 3.0  #: armature resistance R, ohm
    inductance: float = 0.75e-3  #: armature inductance L, H (0 = purely resistive armature)
    kt: float = 0.04  #: torque constant Kt, N·m/A (motor shaft)
    ke: float = 0.04  #: back-EMF constant Ke, V·s/rad (motor shaft)
    gear_ratio: float = 100.0  #: N, motor revolutions per wheel revolution
    friction: float = 0.02  #: viscous friction referred to the wheel, N·m·s/rad
    supply_voltage: float = 24.0  #: V; duty 1.0 applies +V, duty −1.0 applies −V

    def __post_init__(self) -> None:
        for name in ("resistance", "kt", "ke", "gear_ratio", "supply_voltage"):
            _positive(name, getattr(self, name))
        _non_negative("inductance", self.inductance)
        _non_negative("friction", self.friction)

    @property
    def stall_torque(self) -> float:
        """Wheel torque at zero speed and full duty, N·m."""
        return self.gear_ratio * self.kt * self.supply_voltage / self.resistance

    @property
    def no_load_wheel_speed(self) -> float:
        """Wheel speed at full duty with no friction or load, rad/s."""
        return self.supply_voltage / (self.ke * self.gear_ratio)

    @property
    def electrical_time_constant(self) -> float:
        """L/R, s."""
        return self.inductance / self.resistance


@dataclass(frozen=True, slots=True)
class SensorParams:
    """ADC scaling shared by both sensor modes, touch-roller radius and ADC noise."""

    r_s: float = 0.03  #: touch-sensor roller radius, m (paper-notes item 11)
    lateral_full_scale: float = 0.025  #: AN0/AN2 value at 5 V (−value at 0 V), m
    angle_full_scale: float = math.radians(150.0)  #: AN1 value at 5 V (−value at 0 V), rad
    vref: float = 5.0  #: ADC reference voltage, V
    adc_bits: int = 10  #: ADC resolution, bits
    noise_lsb: float = 0.0  #: standard deviation of Gaussian ADC noise, LSB (0 = none)

    def __post_init__(self) -> None:
        _non_negative("r_s", self.r_s)
        _positive("lateral_full_scale", self.lateral_full_scale)
        _positive("angle_full_scale", self.angle_full_scale)
        _positive("vref", self.vref)
        _non_negative("noise_lsb", self.noise_lsb)
        if not (isinstance(self.adc_bits, int) and 1 <= self.adc_bits <= 16):
            raise ValueError(f"adc_bits: must be an int in 1..16, got {self.adc_bits!r}")

    @property
    def adc_max(self) -> int:
        """Largest ADC count (1023 for 10 bits)."""
        return (1 << self.adc_bits) - 1


@dataclass(frozen=True, slots=True)
class EncoderParams:
    """Quadrature encoder on each motor shaft; the gear ratio comes from :class:`MotorParams`."""

    cpr: int = 500  #: lines (cycles) per motor revolution
    quadrature: int = 4  #: edges counted per cycle (×4 decoding)

    def __post_init__(self) -> None:
        if not (isinstance(self.cpr, int) and self.cpr > 0):
            raise ValueError(f"cpr: must be a positive int, got {self.cpr!r}")
        if self.quadrature not in (1, 2, 4):
            raise ValueError(f"quadrature: must be 1, 2 or 4, got {self.quadrature!r}")

    @property
    def counts_per_motor_rev(self) -> int:
        """Counts per motor-shaft revolution (2000 by default)."""
        return self.cpr * self.quadrature


@dataclass(frozen=True, slots=True)
class Segment:
    """One piece of the seam: ``Segment("line", length=...)`` or ``Segment("arc", radius, angle)``.

    An arc's ``angle`` is signed: positive turns left (counter-clockwise), negative turns right.
    """

    kind: SegmentKind
    length: float = 0.0  #: line length, m (lines only)
    radius: float = 0.0  #: arc radius, m (arcs only)
    angle: float = 0.0  #: arc turning angle, rad, signed (arcs only)

    def __post_init__(self) -> None:
        if self.kind == "line":
            _positive("length", self.length)
            if self.radius or self.angle:
                raise ValueError("radius/angle: a line segment takes only length")
        elif self.kind == "arc":
            _positive("radius", self.radius)
            if not (math.isfinite(self.angle) and self.angle != 0.0):
                raise ValueError(f"angle: must be finite and non-zero, got {self.angle!r}")
            if self.length:
                raise ValueError("length: an arc segment takes radius and angle, not length")
        else:
            raise ValueError(f"kind: must be 'line' or 'arc', got {self.kind!r}")

    @property
    def arclength(self) -> float:
        """Length of the segment along the seam, m."""
        if self.kind == "line":
            return self.length
        return self.radius * abs(self.angle)

    @property
    def curvature(self) -> float:
        """Signed curvature, 1/m (left turn > 0)."""
        if self.kind == "line":
            return 0.0
        return math.copysign(1.0 / self.radius, self.angle)


DEFAULT_SEGMENTS: tuple[Segment, ...] = (
    Segment("line", length=0.15),
    Segment("arc", radius=0.30, angle=math.radians(90.0)),
)


@dataclass(frozen=True, slots=True)
class PathSpec:
    """Start pose plus tangent-continuous segments; defaults are the paper-notes path."""

    x0: float = 0.28  #: start point x, m
    y0: float = 0.40  #: start point y, m
    heading0: float = math.radians(20.0)  #: start tangent angle, rad
    segments: tuple[Segment, ...] = field(default=DEFAULT_SEGMENTS)

    def __post_init__(self) -> None:
        for name in ("x0", "y0", "heading0"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name}: must be finite")
        object.__setattr__(self, "segments", tuple(self.segments))  # a list from a config is fine
        if not self.segments:
            raise ValueError("segments: need at least one segment")
        for k, seg in enumerate(self.segments):
            if not isinstance(seg, Segment):
                raise ValueError(f"segments[{k}]: must be a Segment, got {type(seg).__name__}")
