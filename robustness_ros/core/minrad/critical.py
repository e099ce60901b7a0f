"""The ``critical`` strategy: search, refine the closest failure, verify the sphere below it.

The default estimator. Its result says exactly what it knows: ``radius_upper`` is certified
(a failing disturbance, reported in physical units with its direction, was simulated at that
norm: ``R* <= radius_upper``) and ``radius`` is statistical (``n`` iid uniform samples on that
sphere all recovered: its failing fraction is below ``failure_fraction_bound`` with
``confidence``). With ``h = max_radius 2^-iterations``:

1. **origin**: the undisturbed system; a failure means R* = 0.
2. **search**: the seed's bisection for ``iterations // 2`` levels (``samples`` uniform points
   per sphere, stop at the first failure), keeping every failure, closest first. Nothing
   fails at ``max_radius``: more samples there, up to ``samples * iterations``.
3. **refine** (``refine_budget`` for all of it): bisect the closest failure's ray to the
   boundary, then tangent-plane steps and, if they stall, an ES (:mod:`.refine`). Up to two
   other search failures far from it are refined too, abandoned as soon as their plane
   predicts nothing better. The end is bisected twice more.
4. **verify**: up to ``verify_samples`` uniform points at ``radius_upper - h``. All recover:
   that is the lower end. One fails: it is a closer failure (another basin): refine it and
   verify again below the new upper end.

The whole run never spends more than ``2 * samples * iterations`` simulations (the session's
cap). ``refine_budget`` and ``verify_samples`` are this strategy's own settings (the settings
table resolves their defaults when the settings are built). Measured on
half-spaces and thin ellipsoid caps with known R* (bench/bench_coverage.py): the upper end is
within 0.01 of R* and the lower end below R* + 0.005 in every seed, with 120-165 simulations
at the defaults (16 x 8).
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

STARTS = 3              # search failures refined at most (far apart)
FINAL_BISECTIONS = 2    # extra halvings of the closest failure's bracket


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
        """Origin, search, refine, verify (the module docstring) through ``session``."""
        r_max, h = self.max_radius, self.resolution
        rng = np.random.default_rng(self.seed)
        refine_budget = Budget(self.refine_budget)
        warnings: list[str] = []
        state = {"status": "", "cancelled": False, "spheres": 0, "origin": True}
        refined: list[np.ndarray] = []

        def refine_from(point: np.ndarray, target: float | None, near: bool = False) -> None:
            """Bracket the boundary on a failing point's ray (galloping down from it when the
            boundary is probably ``near``), refine, tighten; the status of the refinement that
            found the closest failure (or started from it and found nothing closer) is the run's."""
            r = float(np.linalg.norm(point))
            start = session.fold(point) / r
            refined.append(start)
            best_before = session.best_r
            try:
                ray = Ray(start, h, r_max, hi=r, width=4 * h if near else None)
                session.run_rays([ray], "ray", refine_budget)
                cur, status = refine(session, rng, BoundaryPoint(ray.direction, ray.lo, ray.hi), refine_budget, h,
                                     r_max, target)
                refined.append(cur.direction)
                eta = h / 2 ** FINAL_BISECTIONS
                if status != "abandoned" and cur.lo > 0 and cur.hi - cur.lo > eta:
                    session.run_rays([Ray(cur.direction, eta, r_max, hi=cur.hi, lo=cur.lo)], "ray", refine_budget)
            except OutOfBudget:
                status = "budget"
            if session.best_r < best_before or r <= best_before:  # it found, or started from, the closest failure
                state["status"] = status

        try:
            if not session.origin().recovered:
                state.update(origin=False, status="converged")
                raise _Done
            failures = self._search(session, rng)
            if not failures:
                tried = sum(sp.samples for sp in session.spheres if sp.radius == r_max)
                warnings.append(f"no failure in {tried} uniform samples at max_radius = {r_max:g}: R* >= max_radius "
                                "(statistically); increase max_radius to measure it")
                raise _Done
            refine_from(failures[0], None)
            starts = 1
            for f in failures[1:]:
                if starts >= STARTS or refine_budget.left <= 0:
                    break
                cap = math.acos(min(1.0, session.best_r / np.linalg.norm(f)))  # a flat basin's cap at |f|
                if all(_angle(f, u) > cap for u in refined):
                    refine_from(f, session.best_r)
                    starts += 1
            while session.best_r - h > 0:  # verify below the closest failure; a failure there is refined
                r_v = session.best_r - h
                state["spheres"] += 1
                failed, passed = None, 0
                while passed < self.verify_samples and failed is None:
                    failed = session.uniform(r_v, min(self.samples, self.verify_samples - passed), rng, "verify",
                                             extend=passed > 0)
                    passed += session.last_flags.count(True)
                if failed is None:
                    break
                refine_from(failed, None, near=True)
        except Cancelled:
            state["cancelled"] = True
        except (OutOfBudget, _Done):
            pass
        session.finish()
        return self._outcome(session, state, warnings)

    def _search(self, session: Session, rng) -> list[np.ndarray]:
        """The seed's bisection for ``iterations // 2`` levels; the failures, closest first."""
        failures: list[np.ndarray] = []
        lo, hi, radius = 0.0, self.max_radius, self.max_radius
        for _ in range(max(1, self.iterations // 2)):
            f = session.uniform(radius, self.samples, rng, "search")
            if f is not None:
                failures.insert(0, f)
                hi = radius
            else:
                lo = radius
            if lo >= self.max_radius:
                break
            radius = (lo + hi) / 2
        budget = self.samples * self.iterations
        tried = sum(sp.samples for sp in session.spheres)
        while not failures and tried < budget:  # nothing failed at max_radius yet: look harder there
            f = session.uniform(self.max_radius, min(self.samples, budget - tried), rng, "search", extend=True)
            tried = sum(sp.samples for sp in session.spheres)
            if f is not None:
                failures = [f]
        return failures

    def _outcome(self, session: Session, state: dict, warnings: list[str]) -> Outcome:
        if not state["origin"]:
            warnings.append("the undisturbed system does not recover: R* = 0; check the attractor and failure "
                            "criteria")
            r_lo, n_lo, bound = 0.0, 0, None
        else:
            r_lo, n_lo, bound = session.lower_end()
        if session.total.left <= 0 and not state["cancelled"] and session.best is not None and \
                r_lo < session.best_r - self.resolution - 1e-12:
            warnings.append(f"the run's {self.total} simulations were spent before a sphere just "
                            "below the closest failure was verified: the lower end is further down")
        if state["status"] == "budget":
            warnings.append("refine_budget ran out before the refinement of the closest failure converged: "
                            "the upper end may be above R* by more than the resolution")
        elif state["status"] == "stalled":
            warnings.append("the refinement of the closest failure stalled (a kink or a rough boundary?): "
                            "the upper end may be above R* by more than the resolution")
        if state["spheres"] > 1:
            warnings.append(f"{state['spheres']} verification spheres were tested (failures below the refined one): "
                            f"the lower end's statement holds at >= {1 - state['spheres'] * (1 - self.confidence):.0%} "
                            "overall")
        best = session.best
        r_hi = session.best_r if best is not None else self.max_radius
        if not state["origin"]:
            best, r_hi = np.zeros(session.d), 0.0
        return Outcome(r_lo, r_hi, closest=best, closest_norm=None if best is None else float(r_hi), bound=bound,
                       lower_samples=n_lo, warnings=warnings, cancelled=state["cancelled"],
                       origin_recovered=state["origin"],
                       refinement=state["status"] or ("none" if best is None else ""),
                       phase_simulations=dict(session.phase_simulations))
