"""sin/cos by a 256-entry table with linear interpolation (the PIC18 ``sin16`` routine).

Angles are 16-bit binary angles (BAM): 65536 counts = one turn, so wrapping an angle is free and
exact (two's-complement wrap of 16 bits is the modulo-2*pi the trig needs). The output is Q1.14,
where +1.0 is exactly 16384.

Algorithm (bit-exact with firmware/asm/routines.asm): ``i = theta >> 8``, ``f = theta & 0xFF``,
``y = T[i] + (((T[i+1] - T[i]) * f + 128) >> 8)`` with ``T[k] = round(16384 * sin(2*pi*k/256))``
for k = 0..256. Maximum error over all 65536 angles (measured exhaustively by the tests against
float64 sin): see :data:`SIN_MAX_ERROR_LSB`.

Radian inputs: :func:`rad_to_bam_const` gives the multiplier that turns a Q-format angle into a
BAM with one 16x16 multiply and a rounding shift; its extra error is bounded and tested too.
"""

from __future__ import annotations

import math

from firmware.fixedpoint.ops import shr_round, wrap
from firmware.fixedpoint.types import BYTE_BITS, BYTE_MASK, INT16_BITS, Q1_14, Q, int_max

TABLE_BITS = 8
TABLE_SIZE = 1 << TABLE_BITS  # entries per turn; one guard entry follows
BAM_BITS = INT16_BITS
BAM_TURN = 1 << BAM_BITS
QUARTER_TURN = BAM_TURN // 4
SIN_FMT = Q1_14
SIN_ONE = 1 << SIN_FMT.frac_bits
_ROUND_HALF = 1 << (BYTE_BITS - 1)

#: Q1.14 samples of one turn plus the guard entry T[256] = T[0].
SIN_TABLE: tuple[int, ...] = tuple(
    round(SIN_ONE * math.sin(2 * math.pi * k / TABLE_SIZE)) for k in range(TABLE_SIZE + 1)
)

#: Measured bound of |sin16(theta) - sin(2*pi*theta/65536)| over all theta, in Q1.14 LSB.
#: Table rounding (1/2 LSB) + interpolation curvature ((2*pi/256)**2/8 = 1.23 LSB) + output
#: rounding (1/2 LSB) bound it by 2.3 LSB; the exhaustive test measures 1.898 LSB.
SIN_MAX_ERROR_LSB = 1.9
SIN_MAX_ERROR = SIN_MAX_ERROR_LSB / SIN_ONE


def sin_bam(theta: int) -> int:
    """sin of a 16-bit binary angle (any int; only its low 16 bits count), Q1.14."""
    theta &= BAM_TURN - 1
    i = theta >> TABLE_BITS
    f = theta & BYTE_MASK
    t0 = SIN_TABLE[i]
    return t0 + (((SIN_TABLE[i + 1] - t0) * f + _ROUND_HALF) >> BYTE_BITS)


def cos_bam(theta: int) -> int:
    """cos of a 16-bit binary angle, Q1.14 (sin of theta + a quarter turn)."""
    return sin_bam(theta + QUARTER_TURN)


def rad_to_bam_const(fmt: Q) -> tuple[int, int]:
    """(k, shift) with ``bam = wrap16(shr_round(x * k, shift))`` for an angle ``x`` in ``fmt``.

    k = round(65536 / (2*pi) * 2**(shift - frac_bits)) is the largest such constant that fits
    int16, so one mul16s does the conversion.
    """
    shift = 0
    ideal = BAM_TURN / (2 * math.pi) / (1 << fmt.frac_bits)
    while round(ideal * (1 << (shift + 1))) <= int_max(INT16_BITS):
        shift += 1
    return round(ideal * (1 << shift)), shift


def rad_to_bam(x: int, fmt: Q) -> int:
    """Binary angle of a radian angle in ``fmt`` (the conversion wraps: angles are periodic)."""
    k, shift = rad_to_bam_const(fmt)
    return wrap(shr_round(x * k, shift), BAM_BITS)


def sintab_inc() -> str:
    """Assembly source of the table (firmware/asm/sintab.inc), aligned for the index trick."""
    lines = [
        "; Generated from firmware/fixedpoint/trig.py SIN_TABLE: Q1.14 sin, 256 entries + guard.",
        "; Aligned to 512 bytes so TBLPTRH:TBLPTRL = SINTAB + 2*i needs no 16-bit add.",
        "        org     SINTAB",
    ]
    words = [t & 0xFFFF for t in SIN_TABLE]
    per_line = 8
    for k in range(0, len(words), per_line):
        chunk = ", ".join(f"0x{w:04X}" for w in words[k : k + per_line])
        lines.append(f"        dw      {chunk}")
    return "\n".join(lines) + "\n"


def sin_rad_error_bound(fmt: Q) -> float:
    """Bound of |sin(to_bam(x)) - sin(x)| over every raw x of a 16-bit radian ``fmt``.

    sin is 1-Lipschitz, so the angle error adds directly: half a BAM step from the rounding
    shift plus max|x| times the constant's error, both in BAM steps of 2*pi/65536 rad.
    """
    k, shift = rad_to_bam_const(fmt)
    ideal = BAM_TURN / (2 * math.pi) / (1 << fmt.frac_bits) * (1 << shift)
    worst_x = max(-fmt.min_raw, fmt.max_raw)
    bam_err = 0.5 + worst_x * abs(k - ideal) / (1 << shift)
    return SIN_MAX_ERROR + bam_err * 2 * math.pi / BAM_TURN
