"""Per-variable range statistics: the evidence for choosing (and narrowing) each Q format.

The :class:`~firmware.fixedpoint.alu.Alu` reports every named result here: its value (min/max),
and every saturation, wrap-around (overflow) and division by zero, counted against the name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware.fixedpoint.types import Q, to_float


@dataclass(slots=True)
class VarStats:
    """Running statistics of one named variable (raw integers in ``fmt``)."""

    fmt: Q
    count: int = 0
    min_raw: int = 0
    max_raw: int = 0
    overflow: int = 0
    saturation: int = 0
    div0: int = 0


class RangeRecorder:
    """Collects :class:`VarStats` by variable name; one format per name."""

    def __init__(self) -> None:
        self._vars: dict[str, VarStats] = {}

    def _stats(self, name: str, fmt: Q) -> VarStats:
        st = self._vars.get(name)
        if st is None:
            st = self._vars[name] = VarStats(fmt)
        elif st.fmt is not fmt and st.fmt != fmt:
            raise ValueError(f"{name}: recorded as {st.fmt}, now reported as {fmt}")
        return st

    def observe(self, name: str, raw: int, fmt: Q) -> None:
        """Record a value; a raw value outside ``fmt`` counts as an overflow too."""
        st = self._vars.get(name)
        if st is None or st.fmt is not fmt:  # the common case (same name, same format) inline
            st = self._stats(name, fmt)
        if st.count == 0:
            st.min_raw = st.max_raw = raw
        elif raw < st.min_raw:
            st.min_raw = raw
        elif raw > st.max_raw:
            st.max_raw = raw
        st.count += 1
        if raw < fmt.min_raw or raw > fmt.max_raw:
            st.overflow += 1

    def saturation(self, name: str, fmt: Q) -> None:
        self._stats(name, fmt).saturation += 1

    def overflow(self, name: str, fmt: Q) -> None:
        self._stats(name, fmt).overflow += 1

    def div0(self, name: str, fmt: Q) -> None:
        self._stats(name, fmt).div0 += 1

    def stats(self, name: str) -> VarStats:
        return self._vars[name]

    def reset(self) -> None:
        self._vars.clear()

    def report(self) -> dict[str, dict[str, object]]:
        """name -> {min, max (real values), min_raw, max_raw, count, overflow, saturation, div0,
        fmt (e.g. "Q3.12/16"), headroom_bits = log2(format max / max |value|)}.

        headroom_bits is None when only zeros (or nothing) were seen; negative means the value
        reached the format's most negative number, whose magnitude exceeds the max by 1 LSB.
        """
        out: dict[str, dict[str, object]] = {}
        for name, st in sorted(self._vars.items()):
            peak = max(abs(st.min_raw), abs(st.max_raw)) if st.count else 0
            headroom = math.log2(st.fmt.max_raw / peak) if peak else None
            out[name] = {
                "min": to_float(st.min_raw, st.fmt) if st.count else None,
                "max": to_float(st.max_raw, st.fmt) if st.count else None,
                "min_raw": st.min_raw if st.count else None,
                "max_raw": st.max_raw if st.count else None,
                "count": st.count,
                "overflow": st.overflow,
                "saturation": st.saturation,
                "div0": st.div0,
                "fmt": str(st.fmt),
                "headroom_bits": headroom,
            }
        return out
