"""Q formats of the master's fixed-point control law, and the compile-time constant formats.

Why one module: the formats are the design decision docs/fixed-point.md ("Control-law variables")
justifies, and the word-length sweep changes them. Variables that add together share one *group*
format so the law needs no rescaling between them; a sweep narrows a group's fraction bits with
``frac_bits_override={"vel": 20}`` (the width stays: a PIC18 C type does not change size).

Groups (width, default format, range, LSB):

=========  ===================================================  ==========  ============
group      variables                                            format      range
=========  ===================================================  ==========  ============
``adc``    ADC counts and d = 2c - 1023                         Q15.0/16    integer
``e``      e1, e2, l_s - l                                      Q-3.34/32   +-0.125 m
``e3``     e3 (the sin/cos routine takes a 16-bit radian angle)  Q2.13/16    +-4 rad
``wheel``  wheel speeds (wire SPEED) and their sum/difference   Q21.10/32   +-2**21 rad/s
``vel``    v, v_d, v~, e1', e2', gamma1*T*v~                    Q2.29/32    +-4 m/s
``rate``   omega, omega_r, omega_d, w~, e3', gamma2*T*w~         Q3.28/32    +-8 rad/s
``acc``    v_d', omega_d'                                       Q5.26/32    +-32 /s^2
``alpha``  alpha1, alpha2                                       Q10.21/32   +-1024
``beta``   beta1_hat, beta2_hat and their update                Q2.29/32    +-4
``u``      u1, u2                                               Q12.19/32   +-4096 N*m
``T``      T1, T2: the wire's TORQUE format (``wire``)          Q3.12/16    +-8 N*m
``s``      s_hat, the curvature table's segment starts          Q3.28/32    +-8 m
=========  ===================================================  ==========  ============

Constants (gains, scales, geometry) are converted at construction, each in the 32-bit format with
the most fraction bits that holds it (:func:`const_format`): their relative error is < 2**-31.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from firmware.fixedpoint.trig import SIN_FMT
from firmware.fixedpoint.types import INT16_BITS, INT32_BITS, Q, to_fixed
from protocol.frames import TORQUE, TORQUE_FRAC_BITS

#: Default format of every group (see the module table; docs/fixed-point.md says why).
DEFAULT_FORMATS: dict[str, Q] = {
    "adc": Q.of(0, INT16_BITS),
    "e": Q.of(34, INT32_BITS),
    "e3": Q.of(13, INT16_BITS),
    "wheel": Q.of(10, INT32_BITS),
    "vel": Q.of(29, INT32_BITS),
    "rate": Q.of(28, INT32_BITS),
    "acc": Q.of(26, INT32_BITS),
    "alpha": Q.of(21, INT32_BITS),
    "beta": Q.of(29, INT32_BITS),
    "u": Q.of(19, INT32_BITS),
    "T": Q.of(TORQUE_FRAC_BITS, INT16_BITS),
    "s": Q.of(28, INT32_BITS),
}

#: Groups whose fraction bits a word-length sweep may narrow (the "key variables").
NARROWABLE = ("e", "e3", "vel", "rate", "acc", "alpha", "beta", "u", "T")
#: Fewest fraction bits an override may leave (below this the law is meaningless).
MIN_FRAC_BITS = 1
#: The wire's speed format (protocol.frames SPEED): what the slaves' STATUS carries.
SPEED_IN_FMT = Q.of(10, INT16_BITS)
#: The torque the wire carries; the law's T1/T2 are raw values of exactly this format.
T_WIRE_FMT = DEFAULT_FORMATS["T"]
assert (T_WIRE_FMT.min_raw, T_WIRE_FMT.max_raw) == (TORQUE.raw_min, TORQUE.raw_max)


@dataclass(frozen=True, slots=True)
class LawFormats:
    """The group formats one law instance uses (defaults plus any sweep overrides)."""

    adc: Q
    e: Q
    e3: Q
    wheel: Q
    vel: Q
    rate: Q
    acc: Q
    alpha: Q
    beta: Q
    u: Q
    T: Q
    s: Q
    sin: Q = SIN_FMT
    wire: Q = T_WIRE_FMT  # T1/T2 leave the law in wire units whatever ``T`` is narrowed to
    #: ``1 << frac_bits`` of each :data:`VARIABLE_GROUP` name's format, in that order: what a raw
    #: output is divided by for its SI value (derived once; the master converts 27 per tick).
    si_divisors: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        divisors = tuple(1 << getattr(self, group).frac_bits for group in VARIABLE_GROUP.values())
        object.__setattr__(self, "si_divisors", divisors)

    @classmethod
    def build(cls, frac_bits_override: Mapping[str, int] | None = None) -> LawFormats:
        """Defaults with the given groups' fraction bits replaced (never more than the default:
        the default is already the most a group's range allows)."""
        fmts = dict(DEFAULT_FORMATS)
        for group, frac in (frac_bits_override or {}).items():
            if group not in NARROWABLE:
                raise ValueError(
                    f"frac_bits_override: {group!r} is not one of {', '.join(NARROWABLE)}"
                )
            default = DEFAULT_FORMATS[group]
            if not (isinstance(frac, int) and MIN_FRAC_BITS <= frac <= default.frac_bits):
                raise ValueError(
                    f"frac_bits_override.{group}: {frac!r} must be an int in "
                    f"{MIN_FRAC_BITS}..{default.frac_bits}"
                )
            fmts[group] = default.with_frac(frac)
        return cls(**fmts)


#: Output name -> group, for reading a :class:`~firmware.law_fixed.FixedOutput` in SI.
VARIABLE_GROUP: dict[str, str] = {
    "e1": "e", "e2": "e", "e3": "e3", "v": "vel", "omega": "rate", "omega_r": "rate",
    "sin_e3": "sin", "cos_e3": "sin",
    "e1_dot": "vel", "e2_dot": "vel", "e3_dot": "rate",
    "v_d": "vel", "omega_d": "rate", "v_d_dot": "acc", "omega_d_dot": "acc",
    "v_tilde": "vel", "omega_tilde": "rate", "alpha1": "alpha", "alpha2": "alpha",
    "u1": "u", "u2": "u", "T1": "wire", "T2": "wire",
    "beta1_hat": "beta", "beta2_hat": "beta", "beta1_next": "beta", "beta2_next": "beta",
}


def const_format(value: float, width: int = INT32_BITS) -> Q:
    """The ``width``-bit format with the most fraction bits whose range holds ``value``."""
    top = (1 << (width - 1)) - 1
    if value == 0.0 or not math.isfinite(value):
        if not math.isfinite(value):
            raise ValueError(f"const_format: {value!r} is not finite")
        return Q.of(width - 1, width)
    frac = width - 1 - math.ceil(math.log2(abs(value))) + 1
    while round(abs(value) * 2.0**frac) > top:
        frac -= 1
    if frac < 0:
        raise ValueError(f"const_format: {value!r} does not fit {width} bits")
    return Q(width - 1 - frac, frac, width)


@dataclass(frozen=True, slots=True)
class Const:
    """A compile-time constant: its raw value, format and the real value it stands for."""

    raw: int
    fmt: Q
    value: float

    @classmethod
    def of(cls, value: float, width: int = INT32_BITS) -> Const:
        fmt = const_format(value, width)
        return cls(to_fixed(value, fmt), fmt, value)
