"""Integer widths and Q-format descriptions for the PIC18 fixed-point library.

The widths are the ones a PIC18 C compiler offers (char, int, short long, long). Every value in the
library is a plain Python ``int`` holding the two's-complement *raw* integer; a :class:`Q` object
says how to read it. ``Q(int_bits, frac_bits, width)`` follows the usual convention: one sign bit,
``int_bits`` integer bits, ``frac_bits`` fraction bits, ``1 + int_bits + frac_bits == width``.
``int_bits`` may be negative (a purely fractional value smaller than 0.5) and ``frac_bits`` may be
zero (a plain integer), so a word-length sweep can move the binary point freely inside a width.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

INT8_BITS = 8
INT16_BITS = 16
INT24_BITS = 24
INT32_BITS = 32
INT64_BITS = 64  # only as the full product of two int32 operands, never a stored variable
BYTE_BITS = 8
BYTE_MASK = (1 << BYTE_BITS) - 1

#: Widths a variable may be stored in (the PIC18 C integer types).
STORAGE_WIDTHS = (INT8_BITS, INT16_BITS, INT24_BITS, INT32_BITS)
#: Widths the library computes in (storage widths plus the 64-bit product of two int32 values).
ALL_WIDTHS = STORAGE_WIDTHS + (INT64_BITS,)


def mask(width: int) -> int:
    """All-ones mask of ``width`` bits."""
    return (1 << width) - 1


def int_min(width: int) -> int:
    """Most negative two's-complement value of ``width`` bits."""
    return -(1 << (width - 1))


def int_max(width: int) -> int:
    """Most positive two's-complement value of ``width`` bits."""
    return (1 << (width - 1)) - 1


@dataclass(frozen=True, slots=True)
class Q:
    """A signed two's-complement fixed-point format: real value = raw * 2**-frac_bits."""

    int_bits: int
    frac_bits: int
    width: int
    # Derived, precomputed so the hot path reads attributes instead of shifting.
    min_raw: int = field(init=False, repr=False, compare=False)
    max_raw: int = field(init=False, repr=False, compare=False)
    mask: int = field(init=False, repr=False, compare=False)
    nbytes: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.width not in ALL_WIDTHS:
            raise ValueError(f"width: {self.width} is not one of {ALL_WIDTHS}")
        if self.frac_bits < 0:
            raise ValueError(f"frac_bits: {self.frac_bits} must be >= 0")
        if 1 + self.int_bits + self.frac_bits != self.width:
            raise ValueError(
                f"int_bits: 1 + {self.int_bits} + {self.frac_bits} != width {self.width}"
            )
        object.__setattr__(self, "min_raw", int_min(self.width))
        object.__setattr__(self, "max_raw", int_max(self.width))
        object.__setattr__(self, "mask", mask(self.width))
        object.__setattr__(self, "nbytes", self.width // BYTE_BITS)

    @classmethod
    def of(cls, frac_bits: int, width: int) -> Q:
        """The format with ``frac_bits`` fraction bits filling ``width``."""
        return cls(width - 1 - frac_bits, frac_bits, width)

    def with_frac(self, frac_bits: int) -> Q:
        """Same width, another binary point (for word-length sweeps)."""
        return Q.of(frac_bits, self.width)

    @property
    def lsb(self) -> Fraction:
        """Value of one raw step."""
        return Fraction(1, 1 << self.frac_bits)

    @property
    def max_value(self) -> Fraction:
        return Fraction(self.max_raw, 1 << self.frac_bits)

    @property
    def min_value(self) -> Fraction:
        return Fraction(self.min_raw, 1 << self.frac_bits)

    def __str__(self) -> str:
        return f"Q{self.int_bits}.{self.frac_bits}/{self.width}"


def to_fixed(value: float | Fraction | int, fmt: Q) -> int:
    """Nearest raw value (ties round up, toward +inf), saturated to the format.

    For tests, constants and logging only: firmware code never holds a float.
    """
    scaled = Fraction(value) * (1 << fmt.frac_bits)
    raw = (scaled.numerator * 2 + scaled.denominator) // (2 * scaled.denominator)
    return fmt.min_raw if raw < fmt.min_raw else fmt.max_raw if raw > fmt.max_raw else raw


def from_fixed(raw: int, fmt: Q) -> Fraction:
    """Exact rational value of a raw integer (tests and logging only)."""
    return Fraction(raw, 1 << fmt.frac_bits)


def to_float(raw: int, fmt: Q) -> float:
    """Float value of a raw integer (logging and plots only)."""
    return raw / (1 << fmt.frac_bits)


# Formats used throughout: trig output and the binary angle.
Q1_14 = Q(1, 14, INT16_BITS)  # sin/cos output: +1.0 is exactly representable
Q15_16 = Q(15, 16, INT32_BITS)
