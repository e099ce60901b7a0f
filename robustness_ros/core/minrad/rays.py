"""Where the failure boundary crosses a ray from the origin: bracketed, then bisected.

A :class:`Ray` searches along one direction. The origin recovers, so a failing point on the
ray brackets the boundary; without one it gallops outwards from a guess. With a ``guess``
(where a fitted plane says the boundary is) it tests the guess first, then steps away from it
by ``width``, doubling, until bracketed, then bisects to ``eta``. The session advances several
rays together, one point of each per batch (:meth:`~.session.Session.run_rays`), so estimating
a boundary normal costs a few rounds of the pool, not ``d`` times as many; idle workers run the
points a ray tests after either outcome of its current one ahead of need (:func:`ahead_points`,
:mod:`.lookahead`).
"""

from __future__ import annotations

import copy
import math

import numpy as np


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


class Ray:
    """The boundary along ``direction``: ``hi`` is the smallest failing radius seen (None:
    none yet), ``lo`` the largest recovering radius below it. Done when ``hi - lo <= eta``, or
    when ``r_max`` recovered (no crossing: ``hi`` stays None)."""

    def __init__(self, direction, eta: float, r_max: float, hi: float | None = None, lo: float = 0.0,
                 guess: float | None = None, width: float | None = None):
        self.direction = unit(np.asarray(direction, dtype=float))
        self.eta, self.r_max = eta, r_max
        self.tests: list[tuple[float, bool]] = [(lo, True)] + ([] if hi is None else [(hi, False)])
        self.guess = guess if guess is not None and math.isfinite(guess) and guess > 0 else None
        self.gallop = self.guess is not None or width is not None
        self.step = width if width else 4 * eta
        self.n = 0  # points this ray simulated

    @property
    def hi(self) -> float | None:
        fails = [r for r, ok in self.tests if not ok]
        return min(fails) if fails else None

    @property
    def lo(self) -> float:
        hi = self.hi
        return max(r for r, ok in self.tests if ok and (hi is None or r < hi))

    @property
    def mid(self) -> float | None:
        return None if self.hi is None else (self.lo + self.hi) / 2

    @property
    def done(self) -> bool:
        hi = self.hi
        return self.lo >= self.r_max if hi is None else hi - self.lo <= self.eta

    def next_radius(self) -> float:
        lo, hi = self.lo, self.hi
        if self.n == 0 and self.guess is not None and lo < self.guess < (self.r_max if hi is None else hi):
            return self.guess
        if hi is None:  # gallop outwards
            t = min(self.r_max, max(lo, self.guess or 0.0) + self.step)
            self.step *= 2
            return t
        mid = (lo + hi) / 2
        if self.gallop and lo == 0.0:  # gallop down from the failure, never below the midpoint
            t = max(mid, hi - self.step)
            self.step *= 2
            return t
        return mid

    def tested(self, radius: float, recovered: bool) -> None:
        """Record the outcome of testing ``radius``."""
        self.n += 1
        self.tests.append((float(radius), bool(recovered)))

    def after(self, radius: float, recovered: bool) -> tuple[Ray, float] | None:
        """The ray once ``radius`` gave ``recovered``, and the radius it tests then (``None``: done)."""
        ray = copy.deepcopy(self)
        ray.tested(radius, recovered)
        return None if ray.done else (ray, ray.next_radius())


def ahead_points(rays: list[Ray], radii: list[float], room: int) -> list[np.ndarray]:
    """Up to ``room`` points the rays test next, nearest outcomes first (breadth first over
    the first ray's outcomes, then the next ray's), the point after a recovery before the one
    after a failure: a ray brackets down from a failure, and about two in three of its points
    recover (measured: laikago_push 14 of 21, analytic_ball 20 of 33)."""
    out: list[np.ndarray] = []
    for ray, radius in zip(rays, radii, strict=True):
        frontier = [(ray, radius)]
        while frontier and len(out) < room:
            nxt = []
            for r, t in frontier:
                for recovered in (True, False):
                    step = r.after(t, recovered)
                    if step is not None and len(out) < room:
                        out.append(step[1] * step[0].direction)
                        nxt.append(step)
            frontier = nxt
    return out
