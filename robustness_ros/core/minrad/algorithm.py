"""minRad: bisection over radii for the minimal radius R* of the recoverable set.

The loop is the seed's: bracket ``[0, R_max]``, start at ``R = R_max``, test ``n_s`` points
on the sphere ``|u| = R`` (normalised D); the first failure ends the iteration with
``R_hi = R``, all recovering gives ``R_lo = R``; next ``R`` is the midpoint; after ``n_i``
iterations the resolution is ``R_max * 2^-n_i``. The zero disturbance is simulated first
(an origin that fails means R* = 0). Which points an iteration tests is the strategy's
choice (:mod:`.strategies`).

Determinism with parallel evaluation: an iteration's points are drawn before any is
simulated, in a fixed order, from a generator seeded by ``seed``; the outcome is decided by
the lowest-index failing point and later points are discarded. Radius, history, counted
simulations and closest failure are therefore identical for any number of workers;
``simulations_total`` also counts the discarded (wasted) simulations.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from ..evaluation.contract import Evaluation, as_should_stop
from ..model.records import IterationRecord, TrialRecord
from ..model.spaces import DisturbanceSpace
from ..model.system import TrialResult
from .attractor_check import AttractorCheck, system_warnings
from .confidence import clopper_pearson_upper
from .profile import SphereSample, profile_of
from .result import MinRadResult
from .settings import MinRadSettings
from .strategies import SAMPLERS, Cancelled

ORIGIN_ITERATION = -1  # the iteration number of the zero-disturbance check


Evaluate = Callable[..., Evaluation]


def minimal_radius(
    evaluate: Evaluate,
    space: DisturbanceSpace,
    settings: MinRadSettings,
    *,
    on_trial: Callable[[TrialRecord], None] | None = None,
    on_iteration: Callable[[IterationRecord], None] | None = None,
    should_stop: Callable[[], bool] | threading.Event | None = None,
    check: AttractorCheck | None = None,
    idle_workers: Callable[[], int] | None = None,
    on_extra: Callable[[TrialRecord], None] | None = None,
) -> MinRadResult:
    """Run minRad with ``settings``. ``evaluate(physical (n, d), on_result=, should_stop=) -> Evaluation``
    simulates a batch with minRad's stop-on-first-failure rule (e.g. a partial
    :meth:`EvaluationPool.evaluate`; it is also called with ``stop_on_failure=False`` for
    the adaptive strategy's probes). ``should_stop`` is a callable or a ``threading.Event``.
    The ``critical`` strategy has its own run (:func:`~.critical.critical_radius`), which may
    use the pool's ``idle_workers()`` to simulate ray points ahead of need. With an
    attractor ``check`` (:mod:`.attractor_check`) its origin trial is the run's and its
    trials are counted; without one the origin is simulated here. ``on_extra`` receives the
    trials that ran past a batch's deciding failure (``counted`` False, in no count or
    radius; they take trial ids after the batch's counted ones)."""
    if settings.strategy == "critical":
        from .critical import critical_radius

        return critical_radius(evaluate, space, settings, on_trial=on_trial, on_iteration=on_iteration,
                               should_stop=should_stop, check=check, idle_workers=idle_workers,
                               on_extra=on_extra)
    should_stop = as_should_stop(should_stop)
    max_radius, iterations, confidence = settings.max_radius, settings.iterations, settings.confidence
    d = space.dim
    rng = np.random.default_rng(settings.seed)
    sampler = SAMPLERS[settings.strategy](d, settings.samples)
    spheres: list[SphereSample] = []  # the uniform part of every iteration, for the profile
    history: list[IterationRecord] = []
    warnings: list[str] = []
    counts = {"counted": 0, "total": 0, "trial_id": 0}
    seen: list = []  # every result, for the warnings the system attached
    cancelled = False

    def run(normalized: np.ndarray, iteration: int, radius: float, stop_on_failure: bool = True,
            phase: str = settings.strategy) -> Evaluation:
        physical = space.to_physical(normalized)

        def on_result(i: int, result: TrialResult) -> None:
            if on_trial is not None:
                on_trial(TrialRecord(counts["trial_id"] + i, iteration, radius, normalized[i].copy(),
                                     physical[i].copy(), result, phase))

        extras: list[tuple[int, TrialResult]] = []
        extra = {"on_extra": lambda i, r: extras.append((i, r))} if on_extra is not None and stop_on_failure else {}
        ev = evaluate(physical, on_result=on_result, should_stop=should_stop, stop_on_failure=stop_on_failure,
                      **extra)
        seen.extend(ev.results)
        counts["trial_id"] += len(ev.results)
        if extra:
            for i, r in extras:
                on_extra(TrialRecord(counts["trial_id"], iteration, radius, normalized[i].copy(), physical[i].copy(),
                                     r, phase, counted=False))
                counts["trial_id"] += 1
        counts["counted"] += len(ev.results)
        counts["total"] += ev.executed
        return ev

    def result(r_lo, r_hi, closest, bound_n, origin_ok=True) -> MinRadResult:
        bound = clopper_pearson_upper(0, bound_n, confidence) if bound_n else None
        attractor = system_warnings(seen)
        warnings[:0] = [w for w in attractor if w not in warnings]
        return MinRadResult(
            radius=float(r_lo), radius_upper=float(r_hi), resolution=max_radius * 2.0 ** -iterations,
            history=history, simulations=counts["counted"], simulations_total=counts["total"],
            closest_failure=None if closest is None else space.to_physical(closest),
            closest_failure_normalized=closest,
            closest_failure_norm=None if closest is None else float(np.linalg.norm(closest)),
            failure_fraction_bound=bound, confidence=confidence, warnings=warnings, cancelled=cancelled,
            strategy=settings.strategy, seed=settings.seed, samples=settings.samples, iterations=iterations,
            max_radius=max_radius, dimension_names=space.names, origin_recovered=origin_ok, lower_samples=bound_n,
            profile=profile_of(spheres, confidence), attractor_warnings=attractor)

    if check is not None:
        seen.extend([check.origin, *check.probes])
        counts.update(counted=check.simulations, total=check.executed, trial_id=len(check.records))
        origin = Evaluation(results=[check.origin], executed=0, cancelled=check.cancelled)
    else:
        origin = run(np.zeros((1, d)), ORIGIN_ITERATION, 0.0, phase="origin")
    if origin.cancelled or not origin.results:
        cancelled = True
        return result(0.0, max_radius, None, 0)
    if not origin.results[0].recovered:
        reason = origin.results[0].reason or "failed"
        warnings.append(f"the undisturbed system does not recover ({reason}): R* = 0; check the attractor "
                        "and failure criteria")
        return result(0.0, 0.0, np.zeros(d), 0, origin_ok=False)

    r_lo, r_hi, radius = 0.0, max_radius, max_radius
    closest: np.ndarray | None = None
    bound_n = 0
    for it in range(iterations):
        if should_stop is not None and should_stop():
            cancelled = True
            break
        directions, n_uniform = sampler.propose(radius, rng)
        points = radius * directions
        ev = run(points, it, radius)
        if ev.cancelled:
            cancelled = True
            break
        failed = ev.first_failure
        first_uniform = len(points) - n_uniform
        spheres.append(SphereSample(radius, settings.strategy, max(0, len(ev.results) - first_uniform),
                                    int(failed is not None and failed >= first_uniform),
                                    failed is not None and failed >= first_uniform))
        if failed is None:
            r_lo, bound_n = radius, n_uniform
        else:
            r_hi = radius
            closest = points[failed].copy()
        sampler.observe(directions, failed)
        n_probes = 0
        if failed is not None and sampler.needs_refine(failed):
            def simulate(dirs, it=it, radius=radius):
                nonlocal n_probes
                pev = run(radius * dirs, it, radius, stop_on_failure=False, phase="probe")
                n_probes += len(pev.results)
                if pev.cancelled or len(pev.results) < len(dirs):
                    raise Cancelled
                return np.array([not r.recovered for r in pev.results])
            try:
                sampler.refine(directions[failed], simulate, rng)
            except Cancelled:
                cancelled = True
        rec = IterationRecord(it, radius, failed is None, len(ev.results), len(points), int(failed is not None),
                              r_lo, r_hi, counts["counted"], n_probes)
        history.append(rec)
        if on_iteration is not None:
            on_iteration(rec)
        if cancelled:
            break
        if r_lo >= max_radius:
            break
        radius = (r_lo + r_hi) / 2

    went_up = [h.all_recovered for h in history]
    if history and r_lo >= max_radius:
        warnings.append(f"every sample recovered at max_radius = {max_radius:g}: R* >= max_radius; "
                        "increase max_radius to measure it")
    elif len(went_up) >= 2 and not any(went_up) and not cancelled:
        warnings.append(f"the history only went down: R* < {r_hi:g}, below the smallest radius tested; "
                        "max_radius is too large or iterations too few")
    elif len(went_up) >= 3 and not went_up[0] and all(went_up[1:]) and not cancelled:
        warnings.append(f"the history only went up after max_radius: R* is within {r_hi - r_lo:g} of "
                        f"max_radius = {max_radius:g}; max_radius may be too small")
    return result(r_lo, r_hi, closest, bound_n)
