"""Q formats and the float/rational conversions used by tests and logs."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.fixedpoint.types import (
    INT16_BITS,
    INT32_BITS,
    STORAGE_WIDTHS,
    Q,
    from_fixed,
    int_max,
    int_min,
    mask,
    to_fixed,
)

FAST = settings(max_examples=200, deadline=None)


def test_q_bits_not_summing_to_width_raises():
    with pytest.raises(ValueError, match="int_bits"):
        Q(3, 3, INT16_BITS)


def test_q_unknown_width_raises():
    with pytest.raises(ValueError, match="width"):
        Q(3, 8, 12)


def test_q_negative_int_bits_allowed_for_small_fractions():
    fmt = Q.of(17, INT16_BITS)
    assert fmt.int_bits == -2 and fmt.max_value < Fraction(1, 4)


def test_q_limits_follow_width():
    fmt = Q.of(12, INT16_BITS)
    assert (fmt.min_raw, fmt.max_raw, fmt.mask) == (-32768, 32767, 0xFFFF)
    assert str(fmt) == "Q3.12/16"


def test_q_with_frac_keeps_width():
    assert Q.of(16, INT32_BITS).with_frac(8) == Q(23, 8, INT32_BITS)


@pytest.mark.parametrize("width", STORAGE_WIDTHS)
def test_int_limits_width_match_twos_complement(width):
    assert int_max(width) - int_min(width) == mask(width)


def test_to_fixed_tie_rounds_up():
    fmt = Q.of(0, INT16_BITS)
    assert (to_fixed(2.5, fmt), to_fixed(-2.5, fmt)) == (3, -2)


def test_to_fixed_out_of_range_saturates():
    fmt = Q.of(12, INT16_BITS)
    assert (to_fixed(100.0, fmt), to_fixed(-100.0, fmt)) == (32767, -32768)


@FAST
@given(st.fractions(min_value=-7, max_value=7), st.integers(0, 12))
def test_to_fixed_in_range_within_half_lsb(x, frac):
    fmt = Q.of(frac, INT16_BITS)
    err = from_fixed(to_fixed(x, fmt), fmt) - x
    assert -fmt.lsb / 2 < err <= fmt.lsb / 2
