"""Re-assemble the PIC18 routines, re-count them in gpsim, and hold costs.py to the counts.

Also checks the routines compute what firmware/fixedpoint/ops.py and trig.py compute, so the
cost table belongs to the same algorithm the Python model runs. Skips when gpasm/gpsim are absent.
"""

from __future__ import annotations

import random

import pytest

from firmware.asm import cases
from firmware.asm.harness import Case, int_to_regs, missing_tools, reg_names, regs_to_int, run_cases
from firmware.fixedpoint import costs, ops
from firmware.fixedpoint.trig import cos_bam, sin_bam
from firmware.fixedpoint.types import BYTE_BITS, int_max, int_min

pytestmark = pytest.mark.skipif(
    missing_tools() is not None, reason=f"gpasm/gpsim {missing_tools()}"
)

SEED = 452
N_RANDOM = 24


@pytest.fixture(scope="module")
def measured() -> dict[str, int]:
    return cases.measure_all(run_cases)


def test_asm_measured_table_equals_costs_table(measured):
    assert measured == costs.MEASURED


def test_asm_nullfn_is_call_plus_return(measured):
    assert measured["nullfn"] == costs.CALL_RETURN_CYCLES


@pytest.mark.parametrize("nbytes", cases.ASR_WIDTH_BYTES)
def test_asm_asr_every_count_matches_formula(nbytes):
    counts = [r.cycles for r in run_cases(cases.shift_cases(nbytes))]
    assert counts == [costs.asr_cycles(nbytes, c) for c in range(BYTE_BITS * nbytes)]


def _rand(rng: random.Random, width: int) -> int:
    # Mix uniform values with values near the limits, where saturation lives.
    if rng.random() < 0.3:
        return rng.choice([int_min(width), int_max(width), -1, 0, 1]) + rng.randint(-2, 2)
    return rng.randint(int_min(width), int_max(width))


def _check(batch: list[tuple[Case, int]], prefix: str, nbytes: int) -> None:
    results = run_cases([c for c, _ in batch])
    got = [regs_to_int(r.regs, prefix, nbytes) for r in results]
    assert got == [expected for _, expected in batch]


@pytest.mark.parametrize("op", ["add_wrap", "sub_wrap", "add_sat", "sub_sat"])
def test_asm_add_sub_random_operands_equal_python(op):
    rng = random.Random(SEED)
    fn = {"add_wrap": ops.add_wrap, "sub_wrap": ops.sub_wrap,
          "add_sat": ops.add_sat, "sub_sat": ops.sub_sat}[op]
    batch = []
    for n in cases.ADD_WIDTH_BYTES:
        w = BYTE_BITS * n
        for _ in range(N_RANDOM // 4):
            a, b = ops.wrap(_rand(rng, w), w), ops.wrap(_rand(rng, w), w)
            regs = {**int_to_regs("A", a, n), **int_to_regs("B", b, n)}
            batch.append((Case(f"{op}{w}", regs, reg_names("A", 4)), fn(a, b, w)))
    results = run_cases([c for c, _ in batch])
    for (case, expected), r in zip(batch, results, strict=True):
        n = len([k for k in case.inputs if k.startswith("A")])
        assert regs_to_int(r.regs, "A", n) == expected, case


def test_asm_mul16s_random_operands_equal_exact_product():
    rng = random.Random(SEED)
    batch = []
    for _ in range(N_RANDOM):
        a, b = ops.wrap(_rand(rng, 16), 16), ops.wrap(_rand(rng, 16), 16)
        regs = {**int_to_regs("A", a, 2), **int_to_regs("B", b, 2)}
        batch.append((Case("mul16s", regs, reg_names("R", 4)), a * b))
    _check(batch, "R", 4)


def test_asm_mul32s_random_operands_equal_exact_product():
    rng = random.Random(SEED)
    batch = []
    for _ in range(N_RANDOM):
        a, b = ops.wrap(_rand(rng, 32), 32), ops.wrap(_rand(rng, 32), 32)
        regs = {**int_to_regs("A", a, 4), **int_to_regs("B", b, 4)}
        batch.append((Case("mul32s", regs, reg_names("R", 8)), a * b))
    _check(batch, "R", 8)


def test_asm_mul32lo_random_operands_equal_wrapped_product():
    rng = random.Random(SEED)
    batch = []
    for _ in range(N_RANDOM):
        a, b = ops.wrap(_rand(rng, 32), 32), ops.wrap(_rand(rng, 32), 32)
        regs = {**int_to_regs("A", a, 4), **int_to_regs("B", b, 4)}
        batch.append((Case("mul32lo", regs, reg_names("R", 4)), ops.mul_lo(a, b, 32)))
    _check(batch, "R", 4)


def test_asm_div32s16_random_operands_equal_python_within_worst_case():
    rng = random.Random(SEED)
    batch = []
    for k in range(2 * N_RANDOM):
        d = ops.wrap(_rand(rng, 16), 16) if k % 8 else 0
        # Numerators that mostly give in-range quotients, some that saturate.
        q = rng.randint(-40000, 40000)
        n = ops.saturate(q * d + rng.randint(-abs(d), abs(d)), 32) if d else _rand(rng, 32)
        regs = {**int_to_regs("A", n, 4), **int_to_regs("B", d, 2)}
        case = Case("div32s16", regs, [*reg_names("A", 2), "DFLAGS"])
        batch.append((case, ops.div_sat(n, d, 16)))
    results = run_cases([c for c, _ in batch])
    for (case, (q, sat, div0)), r in zip(batch, results, strict=True):
        assert regs_to_int(r.regs, "A", 2) == q, case
        assert r.regs["DFLAGS"] == (int(sat) << 0 | int(div0) << 1), case
        assert r.cycles <= costs.MEASURED["div32s16"]


def test_asm_sin_cos_sampled_angles_equal_python_table():
    rng = random.Random(SEED)
    angles = [0, 0x3FFF, 0x4000, 0x8000, 0xC000, 0xFFFF]
    angles += [rng.randrange(1 << 16) for _ in range(26)]
    out = reg_names("R", 2)
    batch = [(Case("sin16", int_to_regs("A", t, 2), out), sin_bam(t)) for t in angles]
    batch += [(Case("cos16", int_to_regs("A", t, 2), out), cos_bam(t)) for t in angles]
    _check(batch, "R", 2)


@pytest.mark.parametrize(("n", "m"), cases.NARROW_PAIRS)
def test_asm_narrow_random_values_equal_saturate(n, m):
    rng = random.Random(SEED + n * 10 + m)
    batch = []
    for _ in range(8):
        v = _rand(rng, BYTE_BITS * m) if rng.random() < 0.5 else _rand(rng, BYTE_BITS * n)
        v = ops.wrap(v, BYTE_BITS * n)
        batch.append((Case(f"sat{BYTE_BITS * n}to{BYTE_BITS * m}", int_to_regs("A", v, n),
                           reg_names("A", m)), ops.saturate(v, BYTE_BITS * m)))
    _check(batch, "A", m)


@pytest.mark.parametrize("nbytes", [2, 4, 8])
def test_asm_asr_random_values_equal_python(nbytes):
    rng = random.Random(SEED + nbytes)
    w = BYTE_BITS * nbytes
    batch = []
    for _ in range(12):
        v, c = _rand(rng, w), rng.randrange(w)
        v = ops.wrap(v, w)
        regs = {**int_to_regs("A", v, nbytes), "CNT": c}
        batch.append((Case(f"asr{w}", regs, reg_names("A", nbytes)), ops.asr(v, c)))
    _check(batch, "A", nbytes)


@pytest.mark.parametrize("nbytes", cases.ADD_WIDTH_BYTES)
def test_asm_neg_sat_edge_values_equal_python(nbytes):
    w = BYTE_BITS * nbytes
    values = [0, 1, -1, int_max(w), int_min(w), int_min(w) + 1]
    batch = [(Case(f"neg_sat{w}", int_to_regs("A", v, nbytes), reg_names("A", nbytes)),
              ops.neg_sat(v, w)) for v in values]
    _check(batch, "A", nbytes)
