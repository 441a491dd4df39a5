"""Pure integer operations with the exact semantics of the PIC18 routines (no cycle cost).

These functions are the single definition of every result; :class:`~firmware.fixedpoint.alu.Alu`
wraps them and adds the cycle cost. All take and return raw two's-complement integers.

Rounding rule (documented once, used everywhere): a right shift by ``n > 0`` rounds half up,
``(x + (1 << (n - 1))) >> n`` with Python's arithmetic (floor) shift, so the error is in
``(-1/2, +1/2]`` LSB of the result. Plain :func:`asr` truncates toward -inf (error in ``(-1, 0]``).
Division truncates toward zero, as C does (error magnitude < 1 LSB).
"""

from __future__ import annotations

from firmware.fixedpoint.types import int_max, int_min, mask


def wrap(x: int, width: int) -> int:
    """Two's-complement wrap to ``width`` bits (what the ALU does without a check)."""
    half = 1 << (width - 1)
    return ((x + half) & mask(width)) - half


def saturate(x: int, width: int) -> int:
    """Clamp to the ``width``-bit signed range."""
    lo = int_min(width)
    hi = int_max(width)
    return lo if x < lo else hi if x > hi else x


def fits(x: int, width: int) -> bool:
    """True when ``x`` is representable in ``width`` signed bits."""
    return int_min(width) <= x <= int_max(width)


def add_wrap(a: int, b: int, width: int) -> int:
    return wrap(a + b, width)


def add_sat(a: int, b: int, width: int) -> int:
    return saturate(a + b, width)


def sub_wrap(a: int, b: int, width: int) -> int:
    return wrap(a - b, width)


def sub_sat(a: int, b: int, width: int) -> int:
    return saturate(a - b, width)


def neg_sat(a: int, width: int) -> int:
    """-a, with -min saturating to max (the one value whose negation overflows)."""
    return saturate(-a, width)


def asr(x: int, n: int) -> int:
    """Arithmetic shift right, truncating toward -inf (no rounding)."""
    return x >> n


def shr_round(x: int, n: int) -> int:
    """Shift right by ``n >= 0`` rounding half up; ``n == 0`` returns ``x``."""
    if n <= 0:
        return x
    return (x + (1 << (n - 1))) >> n


def rescale(x: int, shift: int) -> int:
    """Move the binary point: ``shift > 0`` drops fraction bits (rounded), ``< 0`` adds them."""
    if shift >= 0:
        return shr_round(x, shift)
    return x << -shift


def mul_full(a: int, b: int) -> int:
    """Exact product (the 16x16->32 and 32x32->64 routines never overflow)."""
    return a * b


def mul_lo(a: int, b: int, width: int) -> int:
    """Low ``width`` bits of the product, as C's ``long * long`` gives (wraps)."""
    return wrap(a * b, width)


def div_trunc(n: int, d: int) -> int:
    """Quotient truncated toward zero; ``d`` must not be zero."""
    q = abs(n) // abs(d)
    return -q if (n < 0) != (d < 0) else q


def div_sat(n: int, d: int, width: int) -> tuple[int, bool, bool]:
    """32/16 -> ``width`` signed divide: (quotient, saturated, div0).

    Divide by zero returns the limit with the numerator's sign (max for n >= 0) and reports div0;
    a quotient outside the output range saturates.
    """
    if d == 0:
        return (int_max(width) if n >= 0 else int_min(width)), False, True
    q = div_trunc(n, d)
    s = saturate(q, width)
    return s, s != q, False
