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

The whole run never spends more than ``2 * samples * iterations`` simulations. Measured on
half-spaces and thin ellipsoid caps with known R* (bench/bench_coverage.py): the upper end is
within 0.01 of R* and the lower end below R* + 0.005 in every seed, with 120-165 simulations
at the defaults (16 x 8).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np

from ..evaluation.contract import as_should_stop
from ..model.records import IterationRecord, TrialRecord
from ..model.spaces import DisturbanceSpace
from .attractor_check import AttractorCheck, system_warnings
from .profile import profile_of
from .rays import Ray, run_rays, unit
from .refine import BoundaryPoint, refine
from .result import MinRadResult
from .session import Budget, Cancelled, OutOfBudget, Session
from .settings import MinRadSettings

STARTS = 3              # search failures refined at most (far apart)
FINAL_BISECTIONS = 2    # extra halvings of the closest failure's bracket


class _Done(Exception):
    """The run has its answer early (the origin fails, nothing fails at max_radius)."""


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.acos(float(np.clip(unit(a) @ unit(b), -1.0, 1.0)))


def critical_radius(evaluate: Callable, space: DisturbanceSpace, settings: MinRadSettings, *,
                    on_trial: Callable[[TrialRecord], None] | None = None,
                    on_iteration: Callable[[IterationRecord], None] | None = None,
                    should_stop: Callable[[], bool] | threading.Event | None = None,
                    check: AttractorCheck | None = None,
                    idle_workers: Callable[[], int] | None = None,
                    on_extra: Callable[[TrialRecord], None] | None = None) -> MinRadResult:
    """Run the critical strategy (see the module docstring) with ``settings``.
    ``evaluate(physical (n, d), on_result=, should_stop=, stop_on_failure=) -> Evaluation``;
    ``idle_workers()`` (the pool's) lets rays run points ahead of need (:mod:`.lookahead`).
    With an attractor ``check`` its origin trial is the run's (counted, not simulated again).
    ``on_extra`` receives the trials that ran but count for nothing (:mod:`.session`)."""
    s = settings
    d, r_max, h = space.dim, s.max_radius, s.resolution
    session = Session(evaluate, space, total=2 * s.samples * s.iterations, max_radius=r_max,
                      confidence=s.confidence, should_stop=as_should_stop(should_stop), on_trial=on_trial,
                      on_iteration=on_iteration, idle_workers=idle_workers, on_extra=on_extra)
    rng = np.random.default_rng(s.seed)
    refine_budget = Budget(s.refine_budget if s.refine_budget is not None else s.samples * s.iterations)
    verify_samples = s.verify_samples if s.verify_samples is not None else 4 * s.samples
    search_budget = s.samples * s.iterations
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
            run_rays(session, [ray], "ray", refine_budget)
            cur, status = refine(session, rng, BoundaryPoint(ray.direction, ray.lo, ray.hi), refine_budget, h,
                                 r_max, target)
            refined.append(cur.direction)
            eta = h / 2 ** FINAL_BISECTIONS
            if status != "abandoned" and cur.lo > 0 and cur.hi - cur.lo > eta:
                run_rays(session, [Ray(cur.direction, eta, r_max, hi=cur.hi, lo=cur.lo)], "ray", refine_budget)
        except OutOfBudget:
            status = "budget"
        if session.best_r < best_before or r <= best_before:  # it found, or started from, the closest failure
            state["status"] = status

    if check is not None:
        session.start_after(check.simulations, check.executed, len(check.records), [check.origin, *check.probes])
    try:
        if check is not None and check.cancelled:
            raise Cancelled
        origin_ok = check.origin.recovered if check is not None else session.run(np.zeros((1, d)), True, "origin")[0]
        if not origin_ok:
            state.update(origin=False, status="converged")
            raise _Done
        failures = _search(session, rng, s, search_budget)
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
            while passed < verify_samples and failed is None:
                failed = session.uniform(r_v, min(s.samples, verify_samples - passed), rng, "verify",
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
    return _result(session, settings, state, warnings)


def _search(session: Session, rng, s: MinRadSettings, budget: int) -> list[np.ndarray]:
    """The seed's bisection for ``iterations // 2`` levels; the failures, closest first."""
    failures: list[np.ndarray] = []
    lo, hi, radius = 0.0, s.max_radius, s.max_radius
    for _ in range(max(1, s.iterations // 2)):
        f = session.uniform(radius, s.samples, rng, "search")
        if f is not None:
            failures.insert(0, f)
            hi = radius
        else:
            lo = radius
        if lo >= s.max_radius:
            break
        radius = (lo + hi) / 2
    tried = sum(sp.samples for sp in session.spheres)
    while not failures and tried < budget:  # nothing failed at max_radius yet: look harder there
        f = session.uniform(s.max_radius, min(s.samples, budget - tried), rng, "search", extend=True)
        tried = sum(sp.samples for sp in session.spheres)
        if f is not None:
            failures = [f]
    return failures


def _result(session: Session, s: MinRadSettings, state: dict, warnings: list[str]) -> MinRadResult:
    space = session.space
    if not state["origin"]:
        warnings.append("the undisturbed system does not recover: R* = 0; check the attractor and failure "
                        "criteria")
        r_lo, n_lo, bound = 0.0, 0, None
    else:
        r_lo, n_lo, bound = session.lower_end()
    if session.total.left <= 0 and not state["cancelled"] and session.best is not None and \
            r_lo < session.best_r - s.resolution - 1e-12:
        warnings.append(f"the run's {2 * s.samples * s.iterations} simulations were spent before a sphere just "
                        "below the closest failure was verified: the lower end is further down")
    if state["status"] == "budget":
        warnings.append("refine_budget ran out before the refinement of the closest failure converged: "
                        "the upper end may be above R* by more than the resolution")
    elif state["status"] == "stalled":
        warnings.append("the refinement of the closest failure stalled (a kink or a rough boundary?): "
                        "the upper end may be above R* by more than the resolution")
    if state["spheres"] > 1:
        warnings.append(f"{state['spheres']} verification spheres were tested (failures below the refined one): "
                        f"the lower end's statement holds at >= {1 - state['spheres'] * (1 - s.confidence):.0%} overall")
    attractor = system_warnings(session.results)
    warnings[:0] = attractor
    best = session.best
    r_hi = session.best_r if best is not None else s.max_radius
    if not state["origin"]:
        best, r_hi = np.zeros(space.dim), 0.0
    return MinRadResult(
        radius=float(r_lo), radius_upper=float(r_hi), resolution=s.resolution, history=session.history,
        simulations=session.simulations, simulations_total=session.executed,
        closest_failure=None if best is None else space.to_physical(best),
        closest_failure_normalized=None if best is None else best.copy(),
        closest_failure_norm=None if best is None else float(r_hi),
        failure_fraction_bound=bound, confidence=s.confidence, warnings=warnings, cancelled=state["cancelled"],
        strategy=s.strategy, seed=s.seed, samples=s.samples, iterations=s.iterations, max_radius=s.max_radius,
        dimension_names=space.names, origin_recovered=state["origin"], lower_samples=n_lo,
        profile=profile_of(session.spheres, s.confidence), phase_simulations=dict(session.phase_simulations),
        refinement=state["status"] or ("none" if best is None else ""), attractor_warnings=attractor)
