"""Input vectors for every routine, chosen to hit each one's slowest path.

``measure_all`` runs them in one gpsim batch and returns, per routine, the largest CALL..RETURN
count seen: the worst-case figure firmware/fixedpoint/costs.py records. Shift routines are
measured for every count instead (their cost depends only on the count).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from firmware.asm.harness import Case, Result, int_to_regs
from firmware.fixedpoint.types import BYTE_BITS, int_max, int_min

ADD_WIDTH_BYTES = (1, 2, 3, 4)
ASR_WIDTH_BYTES = (1, 2, 3, 4, 8)
NARROW_PAIRS = ((2, 1), (3, 1), (3, 2), (4, 1), (4, 2), (4, 3), (8, 1), (8, 2), (8, 3), (8, 4))

Runner = Callable[[Sequence[Case]], list[Result]]


def _ab(a: int, b: int, nbytes: int) -> dict[str, int]:
    return {**int_to_regs("A", a, nbytes), **int_to_regs("B", b, nbytes)}


def _edge_pairs(nbytes: int) -> list[tuple[int, int]]:
    lo, hi = int_min(BYTE_BITS * nbytes), int_max(BYTE_BITS * nbytes)
    return [(1, 2), (hi, 1), (lo, -1), (hi, -1), (lo, 1), (-1, hi), (lo, lo), (hi, hi)]


def worst_case_cases() -> dict[str, list[Case]]:
    """Routine name -> the cases whose maximum is that routine's worst case."""
    out: dict[str, list[Case]] = {"nullfn": [Case("nullfn", {})]}
    for n in ADD_WIDTH_BYTES:
        w = BYTE_BITS * n
        for op in ("add_wrap", "sub_wrap", "add_sat", "sub_sat"):
            out[f"{op}{w}"] = [Case(f"{op}{w}", _ab(a, b, n)) for a, b in _edge_pairs(n)]
        out[f"neg_sat{w}"] = [
            Case(f"neg_sat{w}", int_to_regs("A", v, n)) for v in (0, 1, -1, int_min(w), int_max(w))
        ]
    for n, m in NARROW_PAIRS:
        name = f"sat{BYTE_BITS * n}to{BYTE_BITS * m}"
        values = (0, -1, int_max(BYTE_BITS * m), int_min(BYTE_BITS * m), int_max(BYTE_BITS * n),
                  int_min(BYTE_BITS * n), int_max(BYTE_BITS * m) + 1, int_min(BYTE_BITS * m) - 1)
        out[name] = [Case(name, int_to_regs("A", v, n)) for v in values]
    mul16 = [(-1, -1), (-32768, -32768), (32767, -32768), (12345, 321), (-2, 3)]
    out["mul16s"] = [Case("mul16s", _ab(a, b, 2)) for a, b in mul16]
    mul32 = [(-1, -1), (int_min(32), int_min(32)), (int_max(32), -7), (123456789, 98765)]
    out["mul32s"] = [Case("mul32s", _ab(a, b, 4)) for a, b in mul32]
    out["mul32lo"] = [Case("mul32lo", _ab(a, b, 4)) for a, b in mul32]
    div = [(65535, 1), (-65535, -1), (-65535, 1), (65535, -1), (-32768, 1), (1, 0), (-1, 0),
           (int_min(32), 1), (int_min(32), -32768), (2**31 - 1, 32767), (-(2**31) + 1, -32767),
           (32767 * 32768 + 32767, -32768), (-1, -32768)]
    out["div32s16"] = [
        Case("div32s16", {**int_to_regs("A", a, 4), **int_to_regs("B", b, 2)}) for a, b in div
    ]
    angles = (0, 1, 0x3FFF, 0x4000, 0x7F80, 0x8001, 0xC0FF, 0xFFFF)
    for fn in ("sin16", "cos16"):
        out[fn] = [Case(fn, int_to_regs("A", t, 2)) for t in angles]
    return out


def shift_cases(nbytes: int) -> list[Case]:
    """asr<8n> for every count 0..8n-1 (value with the sign bit set: sign fill runs)."""
    value = int_min(BYTE_BITS * nbytes) + 1
    return [
        Case(f"asr{BYTE_BITS * nbytes}", {**int_to_regs("A", value, nbytes), "CNT": c})
        for c in range(BYTE_BITS * nbytes)
    ]


def measure_all(run: Runner) -> dict[str, int]:
    """Worst-case cycles (CALL..RETURN inclusive) of every non-shift routine."""
    groups = worst_case_cases()
    flat = [c for cases in groups.values() for c in cases]
    results = iter(run(flat))
    return {name: max(next(results).cycles for _ in cases) for name, cases in groups.items()}


def measure_shifts(run: Runner) -> dict[int, tuple[int, ...]]:
    """Width in bytes -> cycles for each shift count."""
    out: dict[int, tuple[int, ...]] = {}
    for n in ASR_WIDTH_BYTES:
        out[n] = tuple(r.cycles for r in run(shift_cases(n)))
    return out
