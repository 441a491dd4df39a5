"""Pure operations against exact rational arithmetic."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.fixedpoint import ops
from firmware.fixedpoint.types import STORAGE_WIDTHS, int_max, int_min

FAST = settings(max_examples=300, deadline=None)


def ints(width: int) -> st.SearchStrategy[int]:
    return st.integers(int_min(width), int_max(width))


@st.composite
def width_pair(draw):
    w = draw(st.sampled_from(STORAGE_WIDTHS))
    return w, draw(ints(w)), draw(ints(w))


@FAST
@given(width_pair())
def test_add_sat_any_operands_equals_clamped_exact_sum(p):
    w, a, b = p
    exact = a + b
    assert ops.add_sat(a, b, w) == min(max(exact, int_min(w)), int_max(w))


@FAST
@given(width_pair())
def test_add_wrap_any_operands_congruent_mod_2_pow_width(p):
    w, a, b = p
    r = ops.add_wrap(a, b, w)
    assert ops.fits(r, w) and (r - (a + b)) % (1 << w) == 0


@FAST
@given(width_pair())
def test_sub_wrap_in_range_equals_exact(p):
    w, a, b = p
    if ops.fits(a - b, w):
        assert ops.sub_wrap(a, b, w) == a - b == ops.sub_sat(a, b, w)


@pytest.mark.parametrize("w", STORAGE_WIDTHS)
def test_add_sat_exactly_at_limits_saturates_only_beyond(w):
    hi, lo = int_max(w), int_min(w)
    assert ops.add_sat(hi - 1, 1, w) == hi
    assert ops.add_sat(hi, 1, w) == hi
    assert ops.add_sat(lo + 1, -1, w) == lo
    assert ops.add_sat(lo, -1, w) == lo
    assert ops.add_wrap(hi, 1, w) == lo


@pytest.mark.parametrize("w", STORAGE_WIDTHS)
def test_neg_sat_min_gives_max(w):
    assert ops.neg_sat(int_min(w), w) == int_max(w)


@FAST
@given(st.integers(-(2**40), 2**40), st.integers(0, 30))
def test_shr_round_any_value_error_in_half_open_half_lsb(x, n):
    err = ops.shr_round(x, n) - Fraction(x, 1 << n)
    assert Fraction(-1, 2) < err <= Fraction(1, 2)


@FAST
@given(st.integers(-(2**40), 2**40), st.integers(0, 30))
def test_asr_any_value_truncates_toward_minus_infinity(x, n):
    err = ops.asr(x, n) - Fraction(x, 1 << n)
    assert -1 < err <= 0


@FAST
@given(ints(32), ints(16).filter(bool))
def test_div_sat_nonzero_divisor_truncates_toward_zero_or_saturates(n, d):
    q, saturated, div0 = ops.div_sat(n, d, 16)
    exact = Fraction(n, d)
    assert not div0
    if int_min(16) <= int(exact) <= int_max(16):
        assert not saturated and abs(q - exact) < 1 and abs(q) <= abs(exact)
    else:
        assert saturated and q == (int_max(16) if exact > 0 else int_min(16))


@pytest.mark.parametrize(("n", "expected"), [(5, 32767), (0, 32767), (-5, -32768)])
def test_div_sat_zero_divisor_gives_limit_of_numerator_sign(n, expected):
    assert ops.div_sat(n, 0, 16) == (expected, False, True)


def test_div_sat_quotient_at_minimum_not_saturated():
    assert ops.div_sat(-32768, 1, 16) == (-32768, False, False)
    assert ops.div_sat(32768, 1, 16) == (32767, True, False)
