"""The settings of one design optimisation, validated once when the request is resolved.

:func:`resolve_optimize` fills what a request (a goal, a CLI command, a Python call) did
not give from the experiment's ``optimize``, ``minrad`` and ``log`` sections and raises a
:class:`~..model.options.RequestError` naming the first invalid field. The candidates'
minRad runs are one :class:`~..model.minrad_settings.MinRadSettings` (validated there, once);
each generation only replaces its seed. The held-out validation at the end is one
:class:`~..model.validation_settings.ValidationSettings` (its table, its defaults).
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
from ..model.validation_settings import VALIDATION_SETTINGS, ValidationSettings
from .search import GRID_BATCH, default_popsize

METHODS = ("cmaes", "grid")
RESUME_LIMITS = ("budget", "max_generations", "max_time")  # the limits a resumed run may change
RESUME_CHANGES = RESUME_LIMITS + tuple(VALIDATION_SETTINGS)  # ... and how it is validated at the end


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
    validation: ValidationSettings | None = None  # None: the table's defaults for these minRad settings
    also: tuple[Experiment, ...] = ()  # more experiments on the same P: the score is the minimum R* of all

    def __post_init__(self) -> None:
        if self.validation is None:
            object.__setattr__(self, "validation", ValidationSettings.resolve(self.minrad, {}))

    @property
    def experiments(self) -> tuple[Experiment, ...]:
        """Every experiment the score takes the minimum over (the first is ``experiment``)."""
        return (self.experiment, *self.also)

    @property
    def in_flight(self) -> int:
        """The most candidates evaluated at once: a generation (``popsize`` set or not; a
        grid's batch). The held-out validation sends no more at once either."""
        if self.method == "grid":
            return min(self.popsize or GRID_BATCH, math.prod(self.resolution))
        return self.popsize or default_popsize(self.experiment.parameters.dim)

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
                "cma_options": self.cma_options, **self.validation.to_dict(), "experiment": self.experiment.name,
                "experiment_raw": self.experiment.raw, "experiment_source": self.experiment.source,
                "also": [{"raw": e.raw, "source": e.source} for e in self.also]}

    @classmethod
    def from_dict(cls, doc: Mapping) -> OptimizeSettings:
        """The settings :meth:`to_dict` saved (the experiment rebuilt from its saved document)."""
        doc = dict(doc)
        experiment = parse_experiment(doc.pop("experiment_raw"), source=doc.pop("experiment_source", ""))
        doc.pop("experiment")
        doc["also"] = tuple(parse_experiment(e["raw"], source=e.get("source", "")) for e in doc.pop("also", []))
        minrad = MinRadSettings.for_experiment(experiment, samples=doc.pop("samples"),
                                               iterations=doc.pop("iterations"), log_mode=doc.pop("log_mode"))
        doc["resolution"] = tuple(doc["resolution"])
        validation = ValidationSettings.resolve(minrad, {name: doc.pop(name, None) for name in VALIDATION_SETTINGS})
        return cls(experiment=experiment, minrad=minrad, validation=validation, **doc)

    def with_limits(self, *, budget: int | None = None, max_generations: int | None = None,
                    max_time: float | None = None, **validation) -> OptimizeSettings:
        """These settings with the given limits and validation settings (:data:`RESUME_CHANGES`)
        changed, validated."""
        changes: dict[str, Any] = {}
        if any(v is not None for v in validation.values()):
            given = {**self.validation.to_dict(), **{k: v for k, v in validation.items() if v is not None}}
            changes["validation"] = ValidationSettings.resolve(self.minrad, given)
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


def same_parameter_space(first: Experiment, other: Experiment) -> None:
    """Refuse ``other`` (a :class:`RequestError` naming ``experiments``) unless its P has the
    parameters of ``first``'s, in order, with the same bounds: one design must mean the same
    in every experiment of a multi-experiment score."""
    def box(e: Experiment):
        return [(p.name, p.lower, p.upper) for p in e.parameters.parameters]

    if box(first) != box(other):
        raise RequestError("experiments", f"{other.name}'s parameters {box(other)} differ from {first.name}'s "
                                          f"{box(first)} (name, lower, upper): one design must mean the same in each")


def resolve_optimize(
    experiment: str | Experiment, *, method: str | None = None, budget: int | None = None,
    resolution: int | Sequence[int] | None = None, sigma0: float | None = None, popsize: int | None = None,
    samples: int | None = None, iterations: int | None = None, seed: int | None = None,
    max_generations: int | None = None, max_time: float | None = None, log_mode: str | None = None,
    tie_break: bool = False, cma_options: Mapping[str, Any] | None = None, policy: LoadPolicy | None = None,
    also: Sequence[str | Experiment] = (), **validation: int | None,
) -> OptimizeSettings:
    """Validate a request; ``None`` fields take the experiment's ``optimize``/``minrad``/``log``
    defaults (the experiment loaded as ``policy`` allows: :mod:`..model.trust`); ``validation``
    are the ``validate_*`` fields (:data:`~..model.validation_settings.VALIDATION_SETTINGS`);
    ``also`` more experiments on the same P, the score then being the minimum R* over all
    (each measured on its own D with these minRad settings). Raises :class:`RequestError`
    naming the first invalid field."""
    unknown = sorted(set(validation) - set(VALIDATION_SETTINGS))
    if unknown:
        raise TypeError(f"unknown optimisation setting(s) {unknown}")
    exp = request_experiment(experiment, policy)
    minrad = MinRadSettings.for_experiment(exp, samples=samples, iterations=iterations, log_mode=log_mode)
    dim = exp.parameters.dim
    if dim == 0:
        raise RequestError("experiment", f"{exp.name} has no design parameters (its parameters section is empty)")
    refuse_optimisation(exp.explicit)
    others = tuple(request_experiment(e, policy) for e in also)
    for other in others:
        same_parameter_space(exp, other)
        refuse_optimisation(other.explicit)
    if len({e.name for e in (exp, *others)}) != 1 + len(others):
        raise RequestError("experiments", f"names an experiment twice: {[e.name for e in (exp, *others)]}")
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
    held_out = ValidationSettings.resolve(minrad, validation, vars(cfg))
    return OptimizeSettings(exp, method, budget, resolution, float(sigma0), popsize, minrad, int(seed),
                            max_generations, max_time, bool(tie_break),
                            None if cma_options is None else dict(cma_options), held_out, others)
