"""The settings of one design optimisation, validated once when the request is resolved.

:func:`resolve_optimize` fills what a request (a goal, a CLI command, a Python call) did
not give from the experiment's ``optimize``, ``minrad`` and ``log`` sections and raises a
:class:`~..model.options.RequestError` naming the first invalid field. The candidates'
minRad runs are one :class:`~..model.minrad_settings.MinRadSettings` (validated there, once);
each generation only replaces its seed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..minrad.run import request_experiment
from ..model.design import refuse_optimisation
from ..model.experiment import Experiment, parse_experiment
from ..model.minrad_settings import MinRadSettings
from ..model.options import RequestError
from ..model.trust import LoadPolicy
from .search import default_popsize

METHODS = ("cmaes", "grid")
RESUME_LIMITS = ("budget", "max_generations", "max_time")  # what a resumed run may change


@dataclass(frozen=True)
class OptimizeSettings:
    """A complete, validated optimisation request (see :func:`resolve_optimize`).

    ``minrad`` is how every candidate's R* is measured (its seed is replaced by each
    generation's, :func:`~.run.generation_seed`); ``seed`` seeds the search itself.
    """

    experiment: Experiment
    method: str
    budget: int
    resolution: tuple[int, ...]
    sigma0: float
    popsize: int | None
    minrad: MinRadSettings
    seed: int
    max_generations: int | None = None
    max_time: float | None = None
    tie_break: bool = False
    cma_options: dict | None = None  # extra pycma options (JSON values), e.g. {"tolflatfitness": 1}

    @property
    def x0(self) -> np.ndarray:
        """The experiment's default design in normalised P (where CMA-ES starts)."""
        space = self.experiment.parameters
        return space.to_normalized([p.default for p in space.parameters])

    def to_dict(self) -> dict:
        """JSON-ready, for the checkpoint and the report: the minRad settings appear as the
        ``samples``, ``iterations`` and ``log_mode`` they were requested with."""
        return {"method": self.method, "budget": self.budget, "resolution": list(self.resolution),
                "sigma0": self.sigma0, "popsize": self.popsize, "samples": self.minrad.samples,
                "iterations": self.minrad.iterations, "seed": self.seed, "max_generations": self.max_generations,
                "max_time": self.max_time, "log_mode": self.minrad.log_mode, "tie_break": self.tie_break,
                "cma_options": self.cma_options, "experiment": self.experiment.name,
                "experiment_raw": self.experiment.raw, "experiment_source": self.experiment.source}

    @classmethod
    def from_dict(cls, doc: Mapping) -> OptimizeSettings:
        """The settings :meth:`to_dict` saved (the experiment rebuilt from its saved document)."""
        doc = dict(doc)
        experiment = parse_experiment(doc.pop("experiment_raw"), source=doc.pop("experiment_source", ""))
        doc.pop("experiment")
        minrad = MinRadSettings.for_experiment(experiment, samples=doc.pop("samples"),
                                               iterations=doc.pop("iterations"), log_mode=doc.pop("log_mode"))
        doc["resolution"] = tuple(doc["resolution"])
        return cls(experiment=experiment, minrad=minrad, **doc)

    def with_limits(self, *, budget: int | None = None, max_generations: int | None = None,
                    max_time: float | None = None) -> OptimizeSettings:
        """These settings with the given limits (:data:`RESUME_LIMITS`) changed, validated."""
        changes: dict[str, Any] = {}
        if budget is not None:
            changes["budget"] = _positive_int(budget, "budget")
        if max_generations is not None:
            changes["max_generations"] = _positive_int(max_generations, "max_generations")
        if max_time is not None:
            changes["max_time"] = _seconds(max_time, "max_time")
        return replace(self, **changes)


def _positive_int(value, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise RequestError(name, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _seconds(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 or not math.isfinite(value):
        raise RequestError(name, f"must be a positive number of seconds, got {value!r}")
    return float(value)


def _resolution(value, dim: int) -> tuple[int, ...]:
    if isinstance(value, (list, tuple)):
        if len(value) != dim:
            raise RequestError("resolution", f"has {len(value)} entries for {dim} parameters")
        return tuple(_positive_int(v, "resolution") for v in value)
    return (_positive_int(value, "resolution"),) * dim


def resolve_optimize(
    experiment: str | Experiment, *, method: str | None = None, budget: int | None = None,
    resolution: int | Sequence[int] | None = None, sigma0: float | None = None, popsize: int | None = None,
    samples: int | None = None, iterations: int | None = None, seed: int | None = None,
    max_generations: int | None = None, max_time: float | None = None, log_mode: str | None = None,
    tie_break: bool = False, cma_options: Mapping[str, Any] | None = None, policy: LoadPolicy | None = None,
) -> OptimizeSettings:
    """Validate a request; ``None`` fields take the experiment's ``optimize``/``minrad``/``log``
    defaults (the experiment loaded as ``policy`` allows: :mod:`..model.trust`). Raises
    :class:`RequestError` naming the first invalid field."""
    exp = request_experiment(experiment, policy)
    minrad = MinRadSettings.for_experiment(exp, samples=samples, iterations=iterations, log_mode=log_mode)
    dim = exp.parameters.dim
    if dim == 0:
        raise RequestError("experiment", f"{exp.name} has no design parameters (its parameters section is empty)")
    refuse_optimisation(exp.explicit)
    cfg = exp.optimize
    method = method or cfg.method
    if method not in METHODS:
        raise RequestError("method", f"{method!r} is not one of {list(METHODS)}")
    budget = _positive_int(cfg.budget if budget is None else budget, "budget")
    resolution = _resolution(cfg.resolution if resolution is None else resolution, dim)
    sigma0 = cfg.sigma0 if sigma0 is None else sigma0
    if isinstance(sigma0, bool) or not isinstance(sigma0, (int, float)) or not (0 < sigma0 <= 1):
        raise RequestError("sigma0", f"must be a number in (0, 1] (normalised P), got {sigma0!r}")
    popsize = cfg.popsize if popsize is None else _positive_int(popsize, "popsize", 2)
    seed = cfg.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise RequestError("seed", f"must be an integer >= 0, got {seed!r}")
    if max_generations is not None:
        max_generations = _positive_int(max_generations, "max_generations")
    if max_time is not None:
        max_time = _seconds(max_time, "max_time")
    if method == "grid":
        nodes = int(np.prod(resolution))
        if nodes > budget:
            raise RequestError("resolution", f"{' x '.join(map(str, resolution))} = {nodes} grid points exceed "
                                             f"the budget of {budget} evaluations")
    else:
        lam = popsize or default_popsize(dim)
        if budget < lam:
            raise RequestError("budget", f"{budget} evaluations is less than one CMA-ES generation "
                                         f"(popsize {lam}); raise budget or lower popsize")
    return OptimizeSettings(exp, method, budget, resolution, float(sigma0), popsize, minrad, int(seed),
                            max_generations, max_time, bool(tie_break),
                            None if cma_options is None else dict(cma_options))
