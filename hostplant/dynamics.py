"""Integration of the robot: exact zero-order-hold drive solution plus RK4 on the pose.

The reduced dynamics (paper-notes item 2) ``v' = b1·u1``, ``ω' = b2·u2`` together with the wheel and
motor equations form a *linear time-invariant* "drive" subsystem in the states
``z = (v, ω, i1, i2, φ, θ1, θ2)`` whose inputs (torques or duties) are held between control updates.
Its solution over a step of length h is therefore exact: ``z(t+h) = Φ(h)·z(t) + Γ(h)·u`` with
``[Φ Γ; 0 I] = expm([A B; 0 0]·h)``. This keeps the 1 ms step stable and accurate for any armature
time constant L/R (even far below 1 ms), where an explicit RK4 on the current would blow up.

Only the position (x, y) is nonlinear: ``x' = v·cos φ``, ``y' = v·sin φ`` (kinematics (5), which
satisfy the nonholonomic constraint (3) identically). It is integrated with classical RK4 whose
stage values of v and φ come from the exact drive solution at t, t+h/2 and t+h. Because (x, y) do
not feed back, RK4's stages 2 and 3 coincide and the step is Simpson's rule: fourth order in h.
One refinement keeps that true when L/R ≪ h (where v carries a fast current transient Simpson
cannot resolve): the distance D = ∫v dt over the step is an extra exact drive state, and
``Δx = cos φ_m·ΔD + Simpson[v·(cos φ − cos φ_m)]`` (same for y with sin), so the fast part of v is
integrated exactly and Simpson only sees a term that is O(ω·h) small.

Everything in the stepping loop is plain Python floats; numpy is used only to build Φ and Γ once
per distinct step length.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
from numpy.typing import NDArray

# Indices of the drive state vector z. The first N_DYNAMIC states feed back; the rest are pure
# integrators (their columns of A are zero), which the stepping code relies on. IDIST is the
# distance travelled since the start of the current step (reset every step).
IV, IW, II1, II2, IPHI, ITH1, ITH2, IDIST = range(8)
N_STATES = 8
N_DYNAMIC = 4
N_INPUTS = 2

TAU = 2.0 * math.pi
_CACHE_SIZE = 64  #: distinct step lengths whose Φ/Γ are kept (partial steps add entries)

FloatMatrix = NDArray[np.float64]
#: One row of the half-step map: (Φ[k][0..3], Γ[k][0..1]).
Row = tuple[float, float, float, float, float, float]


def wrap_angle(a: float) -> float:
    """Wrap an angle to (−π, π]."""
    w = math.remainder(a, TAU)
    return w + TAU if w <= -math.pi else w


def expm(m: FloatMatrix) -> FloatMatrix:
    """Matrix exponential by scaling and squaring of a Taylor series (numpy has none; no scipy)."""
    norm = float(np.max(np.sum(np.abs(m), axis=1))) if m.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    a = m / (2.0**squarings)
    result = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 20):  # ‖a‖ ≤ 0.25: the remainder is below 1e-30
        term = term @ a / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def zoh_rows(a: FloatMatrix, b: FloatMatrix, h: float) -> tuple[Row, ...]:
    """Rows of the exact map over h for ``z' = A z + B u`` with u held, as Python floats."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * h)
    phi, gamma = e[:n, :n], e[:n, n:]
    if not np.array_equal(phi[:, N_DYNAMIC:], np.eye(n)[:, N_DYNAMIC:]):
        raise ValueError("A: integrator states must not feed back (columns 4..7 must be zero)")
    return tuple(
        (
            float(phi[k, 0]),
            float(phi[k, 1]),
            float(phi[k, 2]),
            float(phi[k, 3]),
            float(gamma[k, 0]),
            float(gamma[k, 1]),
        )
        for k in range(n)
    )


def apply_rows(rows: tuple[Row, ...], z: list[float], u1: float, u2: float) -> list[float]:
    """One exact sub-step: Φ·z + Γ·u, with the integrator states' identity columns added.

    Written out row by row (one line per state, in the order of the indices above) rather than
    as a comprehension: the same products and sums in the same order, so the same floats, at
    two thirds of the cost (the plant runs this ~20 times a tick)."""
    v, w, i1, i2 = z[IV], z[IW], z[II1], z[II2]
    k0, k1, k2, k3, k4, k5, k6, k7 = rows
    return [
        k0[0] * v + k0[1] * w + k0[2] * i1 + k0[3] * i2 + k0[4] * u1 + k0[5] * u2,
        k1[0] * v + k1[1] * w + k1[2] * i1 + k1[3] * i2 + k1[4] * u1 + k1[5] * u2,
        k2[0] * v + k2[1] * w + k2[2] * i1 + k2[3] * i2 + k2[4] * u1 + k2[5] * u2,
        k3[0] * v + k3[1] * w + k3[2] * i1 + k3[3] * i2 + k3[4] * u1 + k3[5] * u2,
        k4[0] * v + k4[1] * w + k4[2] * i1 + k4[3] * i2 + k4[4] * u1 + k4[5] * u2 + z[IPHI],
        k5[0] * v + k5[1] * w + k5[2] * i1 + k5[3] * i2 + k5[4] * u1 + k5[5] * u2 + z[ITH1],
        k6[0] * v + k6[1] * w + k6[2] * i1 + k6[3] * i2 + k6[4] * u1 + k6[5] * u2 + z[ITH2],
        k7[0] * v + k7[1] * w + k7[2] * i1 + k7[3] * i2 + k7[4] * u1 + k7[5] * u2 + z[IDIST],
    ]


def apply_rows_general(
    rows: tuple[Row, ...], z: list[float], u1: float, u2: float
) -> list[float]:
    """:func:`apply_rows` as a loop over the rows (the definition its written-out form follows;
    tests/hostplant/test_perf_master_dynamics.py checks the two agree bit for bit)."""
    v, w, i1, i2 = z[IV], z[IW], z[II1], z[II2]
    out = [
        r0 * v + r1 * w + r2 * i1 + r3 * i2 + g0 * u1 + g1 * u2 for r0, r1, r2, r3, g0, g1 in rows
    ]
    out[IPHI] += z[IPHI]
    out[ITH1] += z[ITH1]
    out[ITH2] += z[ITH2]
    out[IDIST] += z[IDIST]
    return out


class Stepper:
    """Advances (z, x, y) by one step of length h with inputs (u1, u2) held."""

    __slots__ = ("_a", "_b", "_cache")

    def __init__(self, a: FloatMatrix, b: FloatMatrix) -> None:
        if a.shape != (N_STATES, N_STATES) or b.shape != (N_STATES, N_INPUTS):
            raise ValueError(f"A/B: expected shapes (8, 8)/(8, 2), got {a.shape}/{b.shape}")
        self._a = a
        self._b = b
        self._cache: OrderedDict[float, tuple[Row, ...]] = OrderedDict()

    def half_rows(self, h: float) -> tuple[Row, ...]:
        """The exact map over h/2 (cached by h)."""
        rows = self._cache.get(h)
        if rows is None:
            rows = zoh_rows(self._a, self._b, 0.5 * h)
            self._cache[h] = rows
            if len(self._cache) > _CACHE_SIZE:
                self._cache.popitem(last=False)
        return rows

    def step(
        self, z: list[float], x: float, y: float, u1: float, u2: float, h: float
    ) -> tuple[list[float], float, float]:
        """Return (z, x, y) at t + h: exact drive, RK4 (here Simpson) on the position.

        ``z[IDIST]`` must be 0 on entry; it is 0 again in the returned state.
        """
        return self.steps(z, x, y, u1, u2, h, 1)

    def steps(
        self, z: list[float], x: float, y: float, u1: float, u2: float, h: float, n: int
    ) -> tuple[list[float], float, float]:
        """``n`` calls of :meth:`step` in one: the rows are looked up once, and each step's
        cos/sin of its start angle are the previous step's end values (the same floats of the
        same angle), so a step costs two trig calls fewer. The arithmetic is step's, unchanged."""
        rows = self.half_rows(h)
        c = h / 6.0
        p0 = z[IPHI]
        c0, s0 = math.cos(p0), math.sin(p0)
        for _ in range(n):
            zm = apply_rows(rows, z, u1, u2)
            z1 = apply_rows(rows, zm, u1, u2)
            v0, v1 = z[IV], z1[IV]
            pm, p1 = zm[IPHI], z1[IPHI]
            cm, sm = math.cos(pm), math.sin(pm)
            c1, s1 = math.cos(p1), math.sin(p1)
            dist = z1[IDIST]
            z1[IDIST] = 0.0
            x += cm * dist + c * (v0 * (c0 - cm) + v1 * (c1 - cm))
            y += sm * dist + c * (v0 * (s0 - sm) + v1 * (s1 - sm))
            z, c0, s0 = z1, c1, s1
        return z, x, y
