"""Entry points that run minRad on something: a plain function or an experiment's system.

- :func:`estimate_min_radius` is the public Python API: ``recovers(s) -> bool`` (or a
  vectorised ``batch(S) -> bool array``) over a :class:`DisturbanceSpace`, serial or in
  ``workers`` processes.
- :func:`run_experiment_minrad` runs minRad on an experiment through an evaluation pool the
  caller owns (the CLI and the ROS minrad server share one pool across runs).
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Mapping

from ..evaluation import CallableSystemFactory, EvaluationPool, ExperimentSystemFactory, make_pool
from ..model.experiment import Experiment
from ..model.spaces import DisturbanceSpace
from .algorithm import IterationRecord, MinRadResult, TrialRecord, check_settings, minimal_radius


def estimate_min_radius(
    recovers: Callable | None = None,
    space: DisturbanceSpace | None = None,
    *,
    batch: Callable | None = None,
    samples: int = 16,
    iterations: int = 8,
    max_radius: float = 1.0,
    strategy: str = "bisection",
    seed: int = 0,
    workers: int = 1,
    trial_timeout: float | None = None,
    on_trial: Callable[[TrialRecord], None] | None = None,
    on_iteration: Callable[[IterationRecord], None] | None = None,
    should_stop: Callable[[], bool] | threading.Event | None = None,
) -> MinRadResult:
    """Minimal radius of the set where ``recovers`` (physical units) is true.

    ``workers > 1`` evaluates in that many processes (the callables must be picklable, i.e.
    defined at module level); the result is the same as with one worker.
    """
    if not isinstance(space, DisturbanceSpace):
        raise TypeError(f"space must be a DisturbanceSpace, got {space!r}")
    if recovers is None and batch is None:
        raise TypeError("estimate_min_radius needs recovers= (one disturbance -> bool) or batch= ((n, d) -> bools)")
    check_settings(samples, iterations, max_radius, strategy, seed)
    factory = CallableSystemFactory(space, recovers, batch)
    kwargs = {"trial_timeout": trial_timeout} if workers > 1 else {}
    with make_pool(workers, **kwargs) as pool:
        evaluate = functools.partial(pool.evaluate, factory)
        return minimal_radius(evaluate, space, samples=samples, iterations=iterations, max_radius=max_radius,
                              strategy=strategy, seed=seed, on_trial=on_trial, on_iteration=on_iteration,
                              should_stop=should_stop)


def run_experiment_minrad(
    experiment: Experiment,
    pool: EvaluationPool,
    *,
    parameters: Mapping[str, float] | None = None,
    samples: int | None = None,
    iterations: int | None = None,
    max_radius: float | None = None,
    strategy: str | None = None,
    seed: int | None = None,
    record: bool = False,
    on_trial: Callable[[TrialRecord], None] | None = None,
    on_iteration: Callable[[IterationRecord], None] | None = None,
    should_stop: Callable[[], bool] | threading.Event | None = None,
    factory=None,
) -> MinRadResult:
    """minRad on ``experiment``'s system through ``pool``. ``None`` settings take the
    experiment's ``minrad`` defaults; ``parameters`` (design parameters, physical units) are
    validated by ``experiment.parameters.resolve`` (unknown or out-of-bounds values raise
    :class:`SpaceError` naming the parameter). ``record`` asks systems for trajectories
    (they reach ``on_trial``)."""
    cfg = experiment.minrad
    values = experiment.parameters.resolve(parameters)
    factory = factory or ExperimentSystemFactory.from_experiment(experiment)
    evaluate = functools.partial(pool.evaluate, factory, parameters=values, record=record)
    return minimal_radius(
        evaluate, experiment.space,
        samples=cfg.samples if samples is None else samples,
        iterations=cfg.iterations if iterations is None else iterations,
        max_radius=cfg.max_radius if max_radius is None else max_radius,
        strategy=cfg.strategy if strategy is None else strategy,
        seed=cfg.seed if seed is None else seed,
        on_trial=on_trial, on_iteration=on_iteration, should_stop=should_stop)
