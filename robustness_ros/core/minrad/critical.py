"""The ``critical`` strategy: search the ball, refine the closest failure, verify the sphere below it.

The default estimator. Its result says exactly what it knows: ``radius_upper`` is certified
(a failing disturbance, reported in physical units with its direction, was simulated at that
norm: ``R* <= radius_upper``) and the lower end is statistical: ``n`` iid uniform samples on
the sphere ``|u| = radius`` all recovered (its failing fraction is below
``failure_fraction_bound`` with ``confidence``), and ``ball_samples`` points of the ball
``|u| < ball_radius`` (radius uniform, direction uniform) all recovered (the ball's failing
fraction under that distribution is below ``ball_failure_fraction_bound``). With
``h = max_radius 2^-iterations``:

1. **origin**: the undisturbed system; a failure means R* = 0.
2. **search**: ``samples`` uniform points on ``|u| = max_radius``. One fails: the seed's
   bisection for ``iterations // 2`` levels (stop at the first failure), keeping every failure,
   closest first. None fails: the failing set may not reach the outer sphere (a shell, an
   island, rays that fail, recover and fail again), so batches of the whole ball (radii
   stratified in ``[0, max_radius)``, directions uniform) alternate with more samples of the
   outer sphere, up to ``samples * iterations / 2`` search points, until one fails.
3. **refine** (``refine_budget`` for all of it): bisect the closest failure's ray to the
   boundary, then tangent-plane steps and, if they stall, an ES (:mod:`.refine`). Up to two
   other search failures far from it are refined too, abandoned as soon as their plane
   predicts nothing better. The end is bisected twice more. After the verification, a start
   abandoned well above the closest failure (another region) is refined to its own closest
   point.
4. **verify**: up to ``verify_samples`` uniform points at ``radius_upper - h``. All recover:
   that is the lower end. One fails: it is a closer failure (another basin): refine it and
   verify again below the new upper end.
5. **interior**: what the budget has left goes to the ball below the lower end
   (``|u| < radius_upper - h``; while nothing has failed, every eighth batch is the outer
   sphere again). A failure there is a closer region: refine and verify it like the others.

The whole run spends at most ``2 * samples * iterations`` simulations (the session's cap), and
at the defaults nearly all of them: the interior phase is what makes a failing set that does
not reach the outer sphere visible. Separate closest points found by refinement (directions or
radii far apart) are named in a warning. ``refine_budget`` and ``verify_samples`` are this
strategy's own settings (the settings table resolves their defaults). Coverage on systems with
a known R* (bench/bench_coverage.py) is in docs/coverage.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .rays import Ray, unit
from .refine import BoundaryPoint, refine
from .result import Outcome
from .session import Budget, Cancelled, OutOfBudget, Session
from .wording import disturbance_text

STARTS = 3              # search failures refined at most (far apart)
FINAL_BISECTIONS = 2    # extra halvings of the closest failure's bracket
OUTER_EVERY = 8         # interior phase, nothing failed yet: every 8th batch is the outer sphere
REGION_ANGLE = 0.35     # rad: refined closest points further apart than this (or 4 h in radius) are
                        # separate regions


class _Done(Exception):
    """The run has its answer early (the origin fails, nothing fails at max_radius)."""


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.acos(float(np.clip(unit(a) @ unit(b), -1.0, 1.0)))


@dataclass(frozen=True)
class Critical:
    """The default estimator with its settings: ``samples`` per uniform sphere, ``iterations``
    (the resolution ``h = max_radius 2^-iterations``; the search bisects ``iterations // 2``
    levels), every draw from ``seed``, ``confidence`` of the lower end, ``refine_budget``
    simulations for refining failures, ``verify_samples`` uniform points below the closest one."""

    samples: int
    iterations: int
    max_radius: float
    seed: int
    confidence: float
    refine_budget: int
    verify_samples: int

    name: ClassVar[str] = "critical"
    folds: ClassVar[bool] = True  # u_i and -u_i are one trial on a one-sided dimension

    @classmethod
    def from_settings(cls, settings) -> Critical:
        s = settings
        return cls(s.samples, s.iterations, s.max_radius, s.seed, s.confidence, **s.own(cls.name))

    @property
    def total(self) -> int:
        """The cap on the run's simulations."""
        return 2 * self.samples * self.iterations

    @property
    def resolution(self) -> float:
        return self.max_radius * 2.0 ** -self.iterations

    def run(self, session: Session) -> Outcome:
        """Origin, search, refine, verify, interior (the module docstring) through ``session``."""
        return _Run(self, session).execute()


class _Run:
    """One run of :class:`Critical`: its generator, budgets and what it learnt on the way."""

    def __init__(self, strategy: Critical, session: Session):
        self.s, self.session = strategy, session
        self.r_max, self.h = strategy.max_radius, strategy.resolution
        self.rng = np.random.default_rng(strategy.seed)
        self.refine_budget = Budget(strategy.refine_budget)
        self.warnings: list[str] = []
        self.status, self.cancelled, self.spheres, self.origin = "", False, 0, True
        self.refined: list[np.ndarray] = []   # directions refined from (and to): far starts only
        self.minima: list[tuple[float, np.ndarray, bool]] = []  # (radius, point, converged) of each refinement
        self.turn = 0

    def execute(self) -> Outcome:
        session = self.session
        try:
            if not session.origin().recovered:
                self.origin, self.status = False, "converged"
                raise _Done
            failures = self._search()
            if failures:
                self._refine_starts(failures)
                self._verify()
                self._refine_other_regions()
            self._interior()
        except Cancelled:
            self.cancelled = True
        except (OutOfBudget, _Done):
            pass
        session.finish()
        return self._outcome()

    # ---- steps ---------------------------------------------------------------------------

    def _search(self) -> list[np.ndarray]:
        """The outer sphere, then bisection levels below a failure or the ball while none; the
        failures, closest first."""
        session, n_s, r_max = self.session, self.s.samples, self.r_max
        f = session.uniform(r_max, n_s, self.rng, "search")
        if f is None:
            return self._search_inside()
        failures, lo, hi = [f], 0.0, r_max
        for _ in range(max(1, self.s.iterations // 2) - 1):
            radius = (lo + hi) / 2
            f = session.uniform(radius, n_s, self.rng, "search")
            if f is not None:
                failures.insert(0, f)
                hi = radius
            else:
                lo = radius
        return failures

    def _search_inside(self) -> list[np.ndarray]:
        """Nothing failed on the outer sphere: ball batches alternate with more of the sphere."""
        session = self.session
        budget = self.s.samples * self.s.iterations // 2
        spent = self.s.samples
        while spent < budget:
            n = min(self.s.samples, budget - spent)
            if self.turn % 2:
                f = session.uniform(self.r_max, n, self.rng, "search", extend=True)
            else:
                f = session.ball(self.r_max, n, self.rng, "search")
            self.turn += 1
            spent += len(session.last_flags)
            if f is not None:
                return [f]
        return []

    def _refine_starts(self, failures: list[np.ndarray]) -> None:
        """The closest failure, then up to two others outside its cap."""
        session = self.session
        self._refine_from(failures[0], None)
        starts = 1
        for f in failures[1:]:
            if starts >= STARTS or self.refine_budget.left <= 0:
                break
            cap = math.acos(min(1.0, session.best_r / np.linalg.norm(f)))  # a flat basin's cap at |f|
            if all(_angle(f, u) > cap for u in self.refined):
                self._refine_from(f, session.best_r)
                starts += 1

    def _verify(self) -> None:
        """Uniform samples just below the closest failure; a failure there is refined and verified."""
        session, s = self.session, self.s
        while session.best_r - self.h > 0:
            r_v = session.best_r - self.h
            self.spheres += 1
            failed, passed = None, 0
            while passed < s.verify_samples and failed is None:
                failed = session.uniform(r_v, min(s.samples, s.verify_samples - passed), self.rng, "verify",
                                         extend=passed > 0)
                passed += session.last_flags.count(True)
            if failed is None:
                return
            self._refine_from(failed, None, near=True)

    def _refine_other_regions(self) -> None:
        """An extra start abandoned well above the closest failure is another region: refine it
        to its own closest point (the regions warning names it), while ``refine_budget`` lasts."""
        for entry in [m for m in self.minima if not m[2] and m[0] - self.session.best_r > 4 * self.h]:
            if self.refine_budget.left <= 0:
                return
            self.minima.remove(entry)
            self._refine_from(entry[1], None)

    def _interior(self) -> None:
        """The budget's rest on the ball below the lower end (module docstring, step 5); a
        reserve of about one refinement's cost is kept for refining what it finds."""
        session = self.session
        reserve = int(0.3 * (8 + 5 * (session.d - 1)))
        while session.total.left > reserve:
            r_top = session.best_r - self.h if session.best is not None else self.r_max
            if r_top <= self.h:
                return
            n = min(self.s.samples, session.total.left - reserve)
            if session.best is None and self.turn % OUTER_EVERY == 1:
                f = session.uniform(self.r_max, n, self.rng, "search", extend=True)
            else:
                f = session.ball(r_top, n, self.rng, "interior")
            self.turn += 1
            if f is not None:
                self._refine_from(f, None)
                self._verify()

    def _refine_from(self, point: np.ndarray, target: float | None, near: bool = False) -> None:
        """Bracket the boundary on a failing point's ray (galloping down from it when the
        boundary is probably ``near``), refine, tighten; the status of the refinement that
        found the closest failure (or started from it and found nothing closer) is the run's."""
        session, h, r_max = self.session, self.h, self.r_max
        r = float(np.linalg.norm(point))
        start = session.fold(point) / r
        self.refined.append(start)
        best_before = session.best_r
        status = "budget"
        try:
            ray = Ray(start, h, r_max, hi=r, width=4 * h if near else None)
            session.run_rays([ray], "ray", self.refine_budget)
            cur, status = refine(session, self.rng, BoundaryPoint(ray.direction, ray.lo, ray.hi),
                                 self.refine_budget, h, r_max, target)
            self.refined.append(cur.direction)
            eta = h / 2 ** FINAL_BISECTIONS
            if status != "abandoned" and cur.lo > 0 and cur.hi - cur.lo > eta:
                session.run_rays([Ray(cur.direction, eta, r_max, hi=cur.hi, lo=cur.lo)], "ray", self.refine_budget)
            self.minima.append((float(cur.hi), cur.hi * unit(cur.direction), status != "abandoned"))
        except OutOfBudget:
            status = "budget"
        if session.best_r < best_before or r <= best_before:  # it found, or started from, the closest failure
            self.status = status

    # ---- the result ------------------------------------------------------------------------

    def regions(self) -> list[tuple[float, np.ndarray]]:
        """The closest failure found in each region, closest first (the upper end's first):
        where each refinement ended, points within :data:`REGION_ANGLE` and ``4 h`` in radius of a closer one being
        the same region. A refinement abandoned (its plane predicted nothing closer) counts
        only when it ended more than ``4 h`` above the closest failure: on a ball-shaped
        failing set every direction's boundary is at R*, and those are one region."""
        out: list[tuple[float, np.ndarray]] = []
        found = [(self.session.best_r, self.session.best, True)] if self.session.best is not None else []
        for r, p, converged in sorted(found + self.minima, key=lambda m: m[0]):
            if not converged and r - self.session.best_r <= 4 * self.h:
                continue
            if all(_angle(p, q) > REGION_ANGLE or abs(r - rq) > 4 * self.h for rq, q in out):
                out.append((r, p))
        return out

    def _outcome(self) -> Outcome:
        session, s, warnings = self.session, self.s, self.warnings
        if not self.origin:
            warnings.append("the undisturbed system does not recover: R* = 0; check the attractor and failure "
                            "criteria")
            r_lo, n_lo, bound = 0.0, 0, None
        else:
            r_lo, n_lo, bound = session.lower_end()
        best = session.best
        r_hi = session.best_r if best is not None else self.r_max
        r_ball = r_lo if r_lo > 0 else (r_hi if best is not None else 0.0)
        n_ball, ball_bound = session.ball_end(r_ball) if self.origin else (0, None)
        if self.origin and best is None and not self.cancelled:
            warnings.append(f"no failure in {session.simulations} simulations up to max_radius = {self.r_max:g}: "
                            "R* is not measured (it may be beyond max_radius, or a failing set too small for "
                            "the budget to hit lies inside); increase max_radius or the budget")
        if session.total.left <= 0 and not self.cancelled and best is not None and \
                r_lo < session.best_r - self.h - 1e-12:
            warnings.append(f"the run's {s.total} simulations were spent before a sphere just "
                            "below the closest failure was verified: the lower end is further down")
        if self.status == "budget":
            warnings.append("refine_budget ran out before the refinement of the closest failure converged: "
                            "the upper end may be above R* by more than the resolution")
        elif self.status == "stalled":
            warnings.append("the refinement of the closest failure stalled (a kink or a rough boundary?): "
                            "the upper end may be above R* by more than the resolution")
        if self.spheres > 1:
            warnings.append(f"{self.spheres} verification spheres were tested (failures below the refined one): "
                            f"the lower end's statement holds at >= {1 - self.spheres * (1 - s.confidence):.0%} "
                            "overall")
        regions = self.regions()
        if len(regions) > 1 and self.origin:
            space = session.space
            named = "; ".join(f"|u| = {r:.4g} ({disturbance_text(space.names, space.to_physical(p[None])[0])})"
                              for r, p in regions)
            warnings.append(f"failures in {len(regions)} separate regions (the closest failure found in each): "
                            f"{named}; the upper end is the closest, a region not found may be closer still")
        if not self.origin:
            best, r_hi = np.zeros(session.d), 0.0
        return Outcome(r_lo, r_hi, closest=best, closest_norm=None if best is None else float(r_hi), bound=bound,
                       lower_samples=n_lo, ball_radius=r_ball, ball_samples=n_ball, ball_bound=ball_bound,
                       warnings=warnings, cancelled=self.cancelled, origin_recovered=self.origin,
                       refinement=self.status or ("none" if best is None else ""),
                       phase_simulations=dict(session.phase_simulations))

