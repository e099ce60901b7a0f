"""Which points a minRad iteration tests: the strategies.

Strategies differ only in *which* points an iteration tests, so the bracket logic, the
counting and the determinism of :func:`~.algorithm.minimal_radius` are shared. A strategy
proposes the unit directions of an iteration (the last ``n`` of them iid uniform, which is
what the confidence bound may count), observes the outcome, and may run extra *probe*
simulations on the current sphere after a failure (:meth:`Bisection.refine`).

- ``bisection``: the seed's ``n_s`` iid uniform points.
- ``adaptive``: remembers and centres the failing caps (:class:`Adaptive`).

The default, ``critical``, is not a sampler of this loop: it searches, refines the closest
failure and verifies the sphere below it (:mod:`.critical`).
"""

from __future__ import annotations

import math

import numpy as np

from .sampling import directions_near, random_directions, random_rotation


class Bisection:
    """The seed's sampling: ``n_s`` iid uniform points per radius."""

    name = "bisection"

    def __init__(self, d: int, samples: int):
        self.d, self.samples = d, samples

    def propose(self, radius: float, rng: np.random.Generator) -> tuple[np.ndarray, int]:
        """Unit directions for this iteration and how many of them (the last ones) are
        iid uniform (what the confidence bound may count)."""
        return random_directions(self.samples, self.d, rng), self.samples

    def observe(self, directions: np.ndarray, failed_index: int | None) -> None:
        """Learn from an iteration's outcome (the index of its deciding failure, or None)."""

    def needs_refine(self, failed_index: int) -> bool:
        """Whether to call :meth:`refine` after this failure."""
        return False

    def refine(self, direction: np.ndarray, simulate, rng: np.random.Generator) -> None:
        """Extra simulations on the current sphere after a failure (none for the seed's)."""


class Cancelled(Exception):
    """should_stop fired during a strategy's extra simulations."""


class Adaptive(Bisection):
    """Failure-following sampling: remembers where it failed.

    After a failure away from the known centre it locates the centre of the failing cap on
    that sphere (chord midpoints along great circles, see :meth:`refine`; these *probe*
    simulations are counted). Later iterations test the centre first (caps shrink towards it
    as the radius drops), then a few points scattered around it, then ``n_s`` fresh iid
    uniform points. Near an anisotropic minimum the failing set is a small cap that uniform
    points almost never hit; centring on the failures walks into it (bench/bench_minrad.py:
    > 50x fewer simulations in d = 4 and 6)."""

    name = "adaptive"
    CHORD_STEPS = 5  # bisection steps per chord end: the cap's width to 2^-5 of the search range
    SWEEPS = 5       # at most this many centring sweeps per new cap (stops once the centre settles)

    def __init__(self, d: int, samples: int):
        super().__init__(d, samples)
        self.center: np.ndarray | None = None  # centre of the closest failing cap found
        self.angle = math.pi / 2                # that cap's angular radius, rad
        self.scatter = max(2, samples // 4)     # points around the centre per iteration

    def propose(self, radius, rng):
        exploit = np.zeros((0, self.d))
        if self.center is not None:
            # caps shrink towards their centre as the radius drops: look there first
            exploit = np.vstack([self.center, directions_near(self.center, 0.5 * self.angle, self.scatter, rng)])
        return np.vstack([exploit, random_directions(self.samples, self.d, rng)]), self.samples

    def observe(self, directions, failed_index):
        if failed_index is None:
            self.angle = max(1e-3, self.angle * 0.7)

    def needs_refine(self, failed_index: int) -> bool:
        """A failure away from the known centre: locate the centre of its cap."""
        return failed_index != 0 or self.center is None

    def refine(self, direction: np.ndarray, simulate, rng: np.random.Generator) -> None:
        """Centre the failing cap around ``direction`` on the current sphere: along ``d - 1``
        orthogonal great circles through the running centre, bisect for where the cap ends
        on both sides and move to the chord's midpoint (exact for a small round cap in one
        sweep); sweep again while the centre still moves. ``simulate(directions) -> failed
        flags`` runs points of the current sphere."""
        c = _unit(np.asarray(direction, dtype=float))
        span = min(math.pi / 2, 2.5 * self.angle) if self.center is not None else math.pi / 2
        for _ in range(self.SWEEPS):
            c, moved, halves = self._sweep(c, span, simulate, rng)
            if halves:
                self.angle = float(max(1e-3, np.sqrt(np.mean(np.square(halves)))))
                span = min(math.pi / 2, 2.5 * self.angle)
            if moved < 2 * span * 2.0 ** -self.CHORD_STEPS:
                break
        self.center = c

    def _sweep(self, c, span, simulate, rng):
        basis = random_rotation(self.d, rng)
        halves, moved, done = [], 0.0, []
        for b in basis:
            t = b - (b @ c) * c
            for prev in done:  # orthogonal to the directions swept so far
                t = t - (t @ prev) * prev
            if np.linalg.norm(t) < 1e-6:
                continue
            t = _unit(t)
            lo, hi = np.zeros(2), np.full(2, span)  # inside at lo, outside (or range end) at hi
            for _ in range(self.CHORD_STEPS):
                mid = (lo + hi) / 2
                failed = simulate(np.array([math.cos(mid[0]) * c + math.sin(mid[0]) * t,
                                            math.cos(mid[1]) * c - math.sin(mid[1]) * t]))
                lo = np.where(failed, mid, lo)
                hi = np.where(failed, hi, mid)
            ends = (lo + hi) / 2
            shift = (ends[0] - ends[1]) / 2
            c = _unit(math.cos(shift) * c + math.sin(shift) * t)
            moved += shift ** 2
            halves.append((ends[0] + ends[1]) / 2)
            done.append(t)
            if len(done) == self.d - 1:
                break
        return c, math.sqrt(moved), halves


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


SAMPLERS: dict[str, type[Bisection]] = {"bisection": Bisection, "adaptive": Adaptive}
# every strategy: the two samplers of the bisection loop, and the critical strategy (.critical)
STRATEGIES = ("critical", "bisection", "adaptive")
