"""Integer fixed-point arithmetic for the rig's PIC18 firmware, with gpsim-grounded cycle costs.

Typical use in firmware code::

    from firmware.fixedpoint import Alu, Q, SAT, WRAP, RangeRecorder, to_fixed
    E = Q.of(12, 16)                      # Q3.12 in an int16
    alu = Alu(mcu, recorder)              # mcu.spend(cycles) receives every operation's cost
    e = alu.sub(r, y, E, mode=SAT, name="e2")
    p = alu.mul(k, K, e, E, E, name="k_e2")

See docs/fixed-point.md for the formats, rounding, error bounds and the cycle table.
"""

from firmware.fixedpoint.alu import SAT, WRAP, Alu, CycleCounter, CycleSink, Overflow
from firmware.fixedpoint.recorder import RangeRecorder, VarStats
from firmware.fixedpoint.types import (
    INT8_BITS,
    INT16_BITS,
    INT24_BITS,
    INT32_BITS,
    Q1_14,
    Q,
    from_fixed,
    to_fixed,
    to_float,
)

__all__ = [
    "SAT", "WRAP", "Alu", "CycleCounter", "CycleSink", "Overflow", "RangeRecorder", "VarStats",
    "INT8_BITS", "INT16_BITS", "INT24_BITS", "INT32_BITS", "Q", "Q1_14",
    "from_fixed", "to_fixed", "to_float",
]
