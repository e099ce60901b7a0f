"""Variance study: how much R* moves between seeds for each number of samples per radius.

minRad is stochastic: with few samples per sphere a failing cap is missed and
R* comes out too high, and differently for every seed. Running the same design for seeds
``seed, seed + 1, ...`` at several ``n_s`` shows the spread (std, range, IQR) against the
cost (simulations per run), to choose ``n_s`` before an optimisation multiplies it by the
number of candidates. The runs of one ``n_s`` go through the caller's pool concurrently.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ..evaluation.contract import EvaluationPool
from ..minrad.run import request_experiment, run_experiment_minrad
from ..model.minrad_settings import MinRadSettings
from ..model.options import RequestError
from .evaluate import map_threads


@dataclass
class SpreadRow:
    """R* over ``len(radii)`` seeds at ``samples`` per radius."""

    samples: int
    radii: list[float]
    mean: float
    std: float
    min: float
    max: float
    q1: float
    median: float
    q3: float
    iqr: float
    mean_simulations: float

    @classmethod
    def of(cls, samples: int, radii: Sequence[float], simulations: Sequence[int]) -> SpreadRow:
        r = np.asarray(radii, dtype=float)
        q1, med, q3 = np.percentile(r, [25, 50, 75])
        return cls(int(samples), [float(v) for v in r], float(r.mean()), float(r.std(ddof=1)), float(r.min()),
                   float(r.max()), float(q1), float(med), float(q3), float(q3 - q1), float(np.mean(simulations)))


@dataclass
class VarianceStudy:
    experiment: str
    parameters: dict[str, float]
    iterations: int
    repeats: int
    seeds: list[int]
    rows: list[SpreadRow] = field(default_factory=list)
    elapsed: float = 0.0
    cancelled: bool = False

    def to_dict(self) -> dict:
        return asdict(self)


def radius_spread(experiment, pool: EvaluationPool, samples: Sequence[int], repeats: int, *,
                  parameters: Mapping[str, float] | None = None, iterations: int | None = None, seed: int = 0,
                  on_run: Callable[[int, int, float], None] | None = None,
                  on_trial: Callable[[int], None] | None = None,
                  should_stop: Callable[[], bool] | None = None) -> VarianceStudy:
    """R* of one design for seeds ``seed .. seed + repeats - 1`` at each ``samples`` value.
    ``on_run(samples, seed, radius)`` is called after every run, ``on_trial(samples)`` after
    every simulation (for progress). Bad input raises :class:`RequestError` naming the field."""
    if isinstance(samples, (int, np.integer)) or not samples:
        raise RequestError("samples", f"expected a non-empty list of samples per radius, got {samples!r}")
    if isinstance(repeats, bool) or not isinstance(repeats, (int, np.integer)) or repeats < 2:
        raise RequestError("repeats", f"must be an integer >= 2 (a spread needs two runs), got {repeats!r}")
    exp = request_experiment(experiment)
    design = exp.design(parameters)
    settings = [MinRadSettings.for_experiment(exp, samples=n, iterations=iterations, seed=seed, log_mode="off")
                for n in samples]
    seeds = [int(seed) + k for k in range(int(repeats))]
    study = VarianceStudy(exp.name, design, settings[0].iterations, int(repeats), seeds)
    t0 = time.monotonic()
    for s in settings:
        def run(k, s=s):
            trial = None if on_trial is None else (lambda _record, n=s.samples: on_trial(n))
            result = run_experiment_minrad(exp, pool, parameters=design, settings=s.replace(seed=k),
                                           on_trial=trial, should_stop=should_stop)
            if on_run is not None:
                on_run(s.samples, k, result.radius)
            return result

        results = map_threads(run, seeds)
        if any(r.cancelled for r in results):
            study.cancelled = True
            break
        study.rows.append(SpreadRow.of(s.samples, [r.radius for r in results], [r.simulations for r in results]))
    study.elapsed = time.monotonic() - t0
    return study
