"""The seed's bisection over radii, and its failure-following variant: two strategies.

The loop is the seed's: bracket ``[0, R_max]``, start at ``R = R_max``, test ``n_s`` points
on the sphere ``|u| = R`` (normalised D); the first failure ends the iteration with
``R_hi = R``, all recovering gives ``R_lo = R``; next ``R`` is the midpoint; after ``n_i``
iterations the resolution is ``R_max * 2^-n_i``. The zero disturbance comes first (an origin
that fails means R* = 0). The two strategies differ only in *which* points an iteration tests
(a sampler proposes the unit directions, the last ``n`` of them iid uniform, which is what the
confidence bound may count; it may run extra *probe* simulations on the current sphere after a
failure):

- :class:`Bisection`: the seed's ``n_s`` iid uniform points.
- :class:`Adaptive`: remembers and centres the failing caps (:class:`CapFollower`).

Both run over the engine (:class:`~.session.Session`), one iteration record per iteration.
Determinism with parallel evaluation: an iteration's points are drawn before any is
simulated, in a fixed order, from a generator seeded by ``seed``; the outcome is decided by
the lowest-index failing point and later points are discarded. Radius, history, counted
simulations and closest failure are therefore identical for any number of workers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..model.records import IterationRecord
from .confidence import SphereSample, clopper_pearson_upper
from .result import Outcome
from .sampling import directions_near, random_directions, random_rotation
from .session import Cancelled, Session


class UniformSampler:
    """The seed's sampling: ``n_s`` iid uniform points per radius."""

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


class CapFollower(UniformSampler):
    """Failure-following sampling: remembers where it failed.

    After a failure away from the known centre it locates the centre of the failing cap on
    that sphere (chord midpoints along great circles, see :meth:`refine`; these *probe*
    simulations are counted). Later iterations test the centre first (caps shrink towards it
    as the radius drops), then a few points scattered around it, then ``n_s`` fresh iid
    uniform points. Near an anisotropic minimum the failing set is a small cap that uniform
    points almost never hit; centring on the failures walks into it (bench/bench_minrad.py:
    > 50x fewer simulations in d = 4 and 6)."""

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


@dataclass(frozen=True)
class Bisection:
    """The seed's estimator with its settings: ``samples`` uniform points per sphere,
    ``iterations`` halvings of ``[0, max_radius]``, every draw from ``seed``, the lower end's
    bound at ``confidence``. Its points are recorded as drawn (not folded)."""

    samples: int
    iterations: int
    max_radius: float
    seed: int
    confidence: float

    name: ClassVar[str] = "bisection"
    sampler: ClassVar[type[UniformSampler]] = UniformSampler
    total: ClassVar[int | None] = None  # no cap on the run's simulations
    folds: ClassVar[bool] = False

    @classmethod
    def from_settings(cls, settings) -> Bisection:
        s = settings
        return cls(s.samples, s.iterations, s.max_radius, s.seed, s.confidence, **s.own(cls.name))

    def run(self, session: Session) -> Outcome:
        """The loop of the module docstring, through ``session``."""
        max_radius = self.max_radius
        try:
            origin = session.origin(record=False)
        except Cancelled:
            return Outcome(0.0, max_radius, cancelled=True)
        if not origin.recovered:
            return Outcome(0.0, 0.0, closest=np.zeros(session.d), closest_norm=0.0, origin_recovered=False, warnings=[
                f"the undisturbed system does not recover ({origin.reason or 'failed'}): R* = 0; check the "
                "attractor and failure criteria"])
        rng = np.random.default_rng(self.seed)
        sampler = self.sampler(session.d, self.samples)
        r_lo, r_hi, radius = 0.0, max_radius, max_radius
        closest: np.ndarray | None = None
        bound_n, cancelled = 0, False
        for it in range(self.iterations):
            if session.context.should_stop():
                cancelled = True
                break
            directions, n_uniform = sampler.propose(radius, rng)
            points = radius * directions
            try:
                flags = session.run(points, True, self.name, record=False, radius=radius)
            except Cancelled:
                cancelled = True
                break
            failed = next((i for i, ok in enumerate(flags) if not ok), None)
            first_uniform = len(points) - n_uniform
            uniform_failed = failed is not None and failed >= first_uniform
            session.spheres.append(SphereSample(radius, self.name, max(0, len(flags) - first_uniform),
                                                int(uniform_failed), uniform_failed))
            if failed is None:
                r_lo, bound_n = radius, n_uniform
            else:
                r_hi = radius
                closest = points[failed].copy()
            sampler.observe(directions, failed)
            before = session.simulations
            if failed is not None and sampler.needs_refine(failed):
                def simulate(dirs, radius=radius):
                    probes = session.run(radius * dirs, False, "probe", record=False, radius=radius)
                    return np.array([not ok for ok in probes])
                try:
                    sampler.refine(directions[failed], simulate, rng)
                except Cancelled:
                    cancelled = True
            session.record(IterationRecord(it, radius, failed is None, len(flags), len(points), int(failed is not None),
                                           r_lo, r_hi, session.simulations, session.simulations - before))
            if cancelled or r_lo >= max_radius:
                break
            radius = (r_lo + r_hi) / 2
        bound = clopper_pearson_upper(0, bound_n, self.confidence) if bound_n else None
        return Outcome(r_lo, r_hi, closest=closest,
                       closest_norm=None if closest is None else float(np.linalg.norm(closest)), bound=bound,
                       lower_samples=bound_n, warnings=self._warnings(session.history, r_lo, r_hi, cancelled),
                       cancelled=cancelled)

    def _warnings(self, history: list[IterationRecord], r_lo: float, r_hi: float, cancelled: bool) -> list[str]:
        """What the history says about ``max_radius`` and ``iterations``."""
        max_radius = self.max_radius
        went_up = [h.all_recovered for h in history]
        if history and r_lo >= max_radius:
            return [f"every sample recovered at max_radius = {max_radius:g}: R* >= max_radius; "
                    "increase max_radius to measure it"]
        if len(went_up) >= 2 and not any(went_up) and not cancelled:
            return [f"the history only went down: R* < {r_hi:g}, below the smallest radius tested; "
                    "max_radius is too large or iterations too few"]
        if len(went_up) >= 3 and not went_up[0] and all(went_up[1:]) and not cancelled:
            return [f"the history only went up after max_radius: R* is within {r_hi - r_lo:g} of "
                    f"max_radius = {max_radius:g}; max_radius may be too small"]
        return []


@dataclass(frozen=True)
class Adaptive(Bisection):
    """The bisection loop with :class:`CapFollower` choosing the points."""

    name: ClassVar[str] = "adaptive"
    sampler: ClassVar[type[UniformSampler]] = CapFollower
