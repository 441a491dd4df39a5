"""The reference seam: straight lines and circular arcs joined with tangent continuity.

Parametrised by arclength s (m) from the start point. Outside [0, length] the seam is extended
along its end tangents (a straight line before the start and after the end), so a run that goes a
little past the end, or a touch sensor that touches just before the start, still has a well-defined
reference instead of crashing; the curvature there is 0.
"""

from __future__ import annotations

import math
from bisect import bisect_right

from hostplant.params import PathSpec

Pose = tuple[float, float, float]


class Seam:
    """Arclength-parametrised path built from a :class:`PathSpec`."""

    __slots__ = ("spec", "length", "_starts", "_poses", "_kappas", "_end")

    def __init__(self, spec: PathSpec | None = None) -> None:
        self.spec = spec if spec is not None else PathSpec()
        starts: list[float] = []
        poses: list[Pose] = []
        kappas: list[float] = []
        s, pose = 0.0, (self.spec.x0, self.spec.y0, self.spec.heading0)
        for seg in self.spec.segments:
            starts.append(s)
            poses.append(pose)
            kappas.append(seg.curvature)
            pose = _advance(pose, seg.curvature, seg.arclength)
            s += seg.arclength
        self.length: float = s
        self._starts = starts
        self._poses = poses
        self._kappas = kappas
        self._end: Pose = pose

    @property
    def segment_starts(self) -> tuple[float, ...]:
        """Arclength at which each segment begins (the first is 0)."""
        return tuple(self._starts)

    def pose(self, s: float) -> Pose:
        """(x, y, phi) of the seam point at arclength s; phi is continuous (not wrapped)."""
        if s <= 0.0:
            return _advance(self._poses[0], 0.0, s)
        if s >= self.length:
            return _advance(self._end, 0.0, s - self.length)
        k = bisect_right(self._starts, s) - 1
        return _advance(self._poses[k], self._kappas[k], s - self._starts[k])

    def curvature(self, s: float) -> float:
        """Signed curvature at s, 1/m (left turn > 0; 0 on the straight extensions)."""
        if s < 0.0 or s >= self.length:
            return 0.0
        return self._kappas[bisect_right(self._starts, s) - 1]

    def tangent(self, s: float) -> tuple[float, float]:
        """Unit tangent (cos phi, sin phi) at s."""
        phi = self.pose(s)[2]
        return math.cos(phi), math.sin(phi)

    def closest(self, x: float, y: float, *, margin: float = 0.1, step: float = 1e-3) -> float:
        """Arclength of the seam point nearest (x, y), searched on [−margin, length + margin].

        A coarse grid then a golden-section refinement; used once to seed the touch-sensor root
        find, so speed does not matter.
        """
        n = max(2, math.ceil((self.length + 2.0 * margin) / step))
        grid = [-margin + (self.length + 2.0 * margin) * k / n for k in range(n + 1)]
        best = min(grid, key=lambda s: self._dist2(s, x, y))
        lo, hi = best - step, best + step
        g = (math.sqrt(5.0) - 1.0) / 2.0
        for _ in range(60):
            a, b = hi - g * (hi - lo), lo + g * (hi - lo)
            if self._dist2(a, x, y) < self._dist2(b, x, y):
                hi = b
            else:
                lo = a
        return 0.5 * (lo + hi)

    def _dist2(self, s: float, x: float, y: float) -> float:
        px, py, _ = self.pose(s)
        return (px - x) ** 2 + (py - y) ** 2


def _advance(pose: Pose, kappa: float, ds: float) -> Pose:
    """Pose after moving ds along a curve of constant curvature kappa from ``pose``."""
    x, y, phi = pose
    if kappa == 0.0:
        return x + ds * math.cos(phi), y + ds * math.sin(phi), phi
    phi1 = phi + kappa * ds
    return (
        x + (math.sin(phi1) - math.sin(phi)) / kappa,
        y - (math.cos(phi1) - math.cos(phi)) / kappa,
        phi1,
    )
