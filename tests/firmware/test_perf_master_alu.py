"""The Alu's fast paths (plans per call site, the in-range result recorded inline, held charges)
give exactly what the general path gives: ops.py's result, _fit's bookkeeping, the same cycles."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.fixedpoint.alu import SAT, WRAP, Alu, CycleCounter, Overflow
from firmware.fixedpoint.ops import rescale, saturate, shr_round, wrap
from firmware.fixedpoint.recorder import RangeRecorder
from firmware.fixedpoint.types import Q

FAST = settings(max_examples=150, deadline=None)
formats = st.sampled_from([Q.of(f, w) for w in (8, 16, 24, 32) for f in (0, 3, w // 2, w - 1)])
modes = st.sampled_from([SAT, WRAP])


def _stored(v: int, fmt: Q, mode: Overflow) -> int:
    return saturate(v, fmt.width) if mode is SAT else wrap(v, fmt.width)


def _general(op: str, args: tuple, mode: Overflow, name: str | None) -> tuple[int, int]:
    """The result and cycles of ``op`` on a fresh Alu (no plan to reuse)."""
    counter = CycleCounter()
    value = getattr(Alu(counter), op)(*args, mode=mode, name=name)
    return value, counter.cycles


@st.composite
def mul_case(draw):
    fa, fb, fo = draw(formats), draw(formats), draw(formats)
    if fo.frac_bits > fa.frac_bits + fb.frac_bits:
        fo = Q.of(0, fo.width)
    return (draw(st.integers(fa.min_raw, fa.max_raw)), fa,
            draw(st.integers(fb.min_raw, fb.max_raw)), fb, fo)


@FAST
@given(st.lists(mul_case(), min_size=2, max_size=6), modes, st.sampled_from(["p", None]))
def test_alu_mul_one_name_many_formats_equals_fresh_alu(cases, mode, name) -> None:
    # Plans are keyed by the name (or the formats): one name with several format triples, each
    # twice, must never run a stale plan. (No recorder: it allows one format per name.)
    counter = CycleCounter()
    alu = Alu(counter)
    for a, fa, b, fb, fo in cases * 2:
        before = counter.cycles
        got = alu.mul(a, fa, b, fb, fo, mode=mode, name=name)
        value, cycles = _general("mul", (a, fa, b, fb, fo), mode, name)
        shift = fa.frac_bits + fb.frac_bits - fo.frac_bits
        assert got == value == _stored(shr_round(a * b, shift), fo, mode)
        assert counter.cycles - before == cycles


@FAST
@given(st.lists(st.tuples(st.integers(-(2**40), 2**40), formats, formats), min_size=2,
                max_size=6), modes, st.sampled_from(["c", None]))
def test_alu_convert_reused_plans_equal_fresh_alu(cases, mode, name) -> None:
    counter = CycleCounter()
    alu = Alu(counter)
    for x, src, dst in cases * 2:
        before = counter.cycles
        got = alu.convert(x, src, dst, mode=mode, name=name)
        value, cycles = _general("convert", (x, src, dst), mode, name)
        assert got == value == _stored(rescale(x, src.frac_bits - dst.frac_bits), dst, mode)
        assert counter.cycles - before == cycles


@FAST
@given(st.lists(st.tuples(st.sampled_from(["add", "sub", "mul", "convert"]),
                          st.integers(-(2**33), 2**33), st.integers(-(2**33), 2**33)),
                min_size=1, max_size=12), formats, modes)
def test_alu_in_range_results_recorded_inline_equal_fit_records(ops, fmt, mode) -> None:
    # One name per operation kind, values in and out of range: the report (min, max, count,
    # overflow, saturation) is the one _fit alone would build, in any order of the two paths.
    rec = RangeRecorder()
    alu = Alu(CycleCounter(), rec)
    expected = RangeRecorder()
    for op, a, b in ops:
        exact = {"add": a + b, "sub": a - b, "mul": a * b, "convert": a}[op]
        args = {"add": (a, b, fmt), "sub": (a, b, fmt), "mul": (a, fmt, b, Q.of(0, 8), fmt),
                "convert": (a, fmt, fmt)}[op]
        if op == "mul":
            exact = shr_round(a * b, 0)
        got = getattr(alu, op)(*args, mode=mode, name=op)
        ref_alu = Alu(CycleCounter(), expected)
        assert got == ref_alu._fit(exact, fmt, mode, op)
    assert rec.report() == expected.report()


def test_alu_hold_release_spends_once_with_the_total() -> None:
    calls: list[int] = []

    class Sink:
        def spend(self, cycles: int) -> None:
            calls.append(cycles)

    fmt = Q.of(8, 16)
    alu = Alu(Sink())
    alu.add(1, 2, fmt)
    first = calls[-1]
    alu.hold()
    alu.add(1, 2, fmt)
    alu.mul(3, fmt, 4, fmt, fmt)
    assert calls == [first] and alu.held_cycles > first
    held = alu.held_cycles
    assert alu.release() == held and calls == [first, held]
    alu.add(1, 2, fmt)
    assert calls == [first, held, first] and alu.held_cycles == 0
    alu.hold()
    assert alu.release() == 0 and len(calls) == 3  # nothing held: no empty charge
