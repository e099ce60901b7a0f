"""The Python entry points of minRad: settings built here, at the edge, then passed whole.

- :func:`estimate_min_radius`: the public API over a plain function, ``recovers(s) -> bool``
  (or a vectorised ``batch(S) -> bool array``) on a :class:`DisturbanceSpace`, serial or in
  ``workers`` processes.
- :func:`run_experiment_minrad`: minRad on an experiment's system through an evaluation pool
  the caller owns (no log; :class:`~.run.MinRadRun` adds the MCAP log).
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Mapping

from ..evaluation import CallableSystemFactory, EvaluationPool, ExperimentSystemFactory, make_pool
from ..evaluation.contract import as_should_stop
from ..model.experiment import Experiment
from ..model.records import IterationRecord, TrialRecord
from ..model.spaces import DisturbanceSpace
from .algorithm import minimal_radius
from .attractor_check import AttractorCheck, AttractorError, check_attractor
from .result import MinRadResult
from .settings import MinRadSettings, design_parameters

OnTrial = Callable[[TrialRecord], None]
OnIteration = Callable[[IterationRecord], None]
ShouldStop = Callable[[], bool] | threading.Event


def estimate_min_radius(
    recovers: Callable | None = None,
    space: DisturbanceSpace | None = None,
    *,
    batch: Callable | None = None,
    settings: MinRadSettings | None = None,
    workers: int = 1,
    trial_timeout: float | None = None,
    on_trial: OnTrial | None = None,
    on_iteration: OnIteration | None = None,
    should_stop: ShouldStop | None = None,
    **fields,
) -> MinRadResult:
    """Minimal radius of the set where ``recovers`` (physical units) is true.

    Settings are ``settings`` or the keyword ``fields`` of :class:`MinRadSettings`
    (``samples``, ``iterations``, ``max_radius``, ``strategy``, ``seed``, ``confidence``).
    ``workers > 1`` evaluates in that many processes (the callables must be picklable, i.e.
    defined at module level); the result is the same as with one worker.
    """
    if not isinstance(space, DisturbanceSpace):
        raise TypeError(f"space must be a DisturbanceSpace, got {space!r}")
    if recovers is None and batch is None:
        raise TypeError("estimate_min_radius needs recovers= (one disturbance -> bool) or batch= ((n, d) -> bools)")
    settings = settings if settings is not None else MinRadSettings(**fields)
    factory = CallableSystemFactory(space, recovers, batch)
    kwargs = {"trial_timeout": trial_timeout} if workers > 1 else {}
    with make_pool(workers, **kwargs) as pool:
        evaluate = functools.partial(pool.evaluate, factory)
        return minimal_radius(evaluate, space, settings, on_trial=on_trial, on_iteration=on_iteration,
                              should_stop=should_stop, idle_workers=pool.idle_workers)


def run_experiment_minrad(
    experiment: Experiment,
    pool: EvaluationPool,
    *,
    parameters: Mapping[str, float] | None = None,
    settings: MinRadSettings | None = None,
    record: bool = False,
    on_trial: OnTrial | None = None,
    on_iteration: OnIteration | None = None,
    should_stop: ShouldStop | None = None,
    factory=None,
    on_extra: OnTrial | None = None,
    **fields,
) -> MinRadResult:
    """minRad on ``experiment``'s system through ``pool``, without a log.

    ``settings`` (or the ``fields`` of :meth:`MinRadSettings.for_experiment`: what is not
    given takes the experiment's ``minrad`` defaults); ``parameters`` are design parameters
    in physical units (unknown or out-of-bounds names raise a ``RequestError`` naming
    ``parameters``); ``record`` asks systems for trajectories (they reach ``on_trial``);
    ``on_extra`` gets the trials that ran but are not counted (a log keeps them)."""
    settings = settings if settings is not None else MinRadSettings.for_experiment(experiment, **fields)
    values = design_parameters(experiment, parameters)
    factory = factory or ExperimentSystemFactory.from_experiment(experiment)
    evaluate = functools.partial(pool.evaluate, factory, parameters=values, record=record)
    check = attractor_check(experiment, evaluate, settings, on_trial=on_trial, should_stop=should_stop)
    refuse_unstable(experiment, check)
    return minimal_radius(evaluate, experiment.space, settings, on_trial=on_trial, on_iteration=on_iteration,
                          should_stop=should_stop, check=check,
                          idle_workers=getattr(pool, "idle_workers", None), on_extra=on_extra)


def attractor_check(experiment: Experiment, evaluate, settings: MinRadSettings, *, on_trial: OnTrial | None = None,
                    should_stop: ShouldStop | None = None) -> AttractorCheck:
    """The experiment's attractor check (:mod:`.attractor_check`): the origin, and the tiny
    sphere unless ``attractor.stability_check`` is false."""
    att = experiment.attractor
    return check_attractor(evaluate, experiment.space, radius=att.stability_radius,
                           samples=att.stability_samples if att.stability_check else 0, seed=settings.seed,
                           on_trial=on_trial, should_stop=as_should_stop(should_stop))


def refuse_unstable(experiment: Experiment, check: AttractorCheck) -> None:
    """Raise :class:`AttractorError` when the check found the settled state is not an attractor."""
    problem = check.problem()
    if problem and experiment.attractor.stability_check:
        raise AttractorError(f"{experiment.name}: {problem}")
