"""The settings of one minRad run: one frozen object, validated once, passed whole.

A goal, a CLI command and a Python call all name an experiment plus optional overrides.
:meth:`MinRadSettings.for_experiment` fills what was not given from the experiment's
``minrad`` and ``log`` sections and validates the result; the algorithm, the log and the
ROS feedback then read that one object. Every invalid value raises a :class:`RequestError`
naming its field (``samples``, ``strategy`` ...), so the ROS server and the CLI reject bad
input with the same words, before any simulation or log exists.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

from ..model.experiment import LOG_MODES, Experiment, ExperimentError, load_experiment
from ..model.spaces import SpaceError
from ..model.trust import LoadPolicy
from .strategies import STRATEGIES

MAX_ITERATIONS = 40  # 2^-40 of max_radius is below any simulation's resolution


class RequestError(ValueError):
    """A request field is invalid; ``field`` names it (e.g. ``samples``)."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"{field_name}: {message}")
        self.field = field_name


MinRadError = RequestError  # the name the Python API has always raised


def _int_at_least(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not hasattr(value, "__index__") or int(value) < minimum:
        word = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise RequestError(name, f"must be {word}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class MinRadSettings:
    """How one minRad run samples and what it logs.

    ``samples`` points per tested radius (n_s), ``iterations`` bisection steps (n_i, the
    resolution is ``max_radius * 2^-n_i``), ``max_radius`` the largest radius tested
    (normalised), ``strategy`` which points an iteration tests (:data:`STRATEGIES`),
    ``seed`` for every random draw, ``log_mode`` what the MCAP log keeps, ``confidence``
    of the statistical statement about the lower end. The ``critical`` strategy also reads
    ``refine_budget`` (simulations for refining failures, default ``samples * iterations``)
    and ``verify_samples`` (uniform points on the sphere below the closest failure, default
    ``4 * samples``).
    """

    samples: int = 16
    iterations: int = 8
    max_radius: float = 1.0
    strategy: str = "critical"
    seed: int = 0
    log_mode: str = "off"
    confidence: float = 0.95
    refine_budget: int | None = None
    verify_samples: int | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "samples", _int_at_least(self.samples, "samples", 1))
        iterations = _int_at_least(self.iterations, "iterations", 1)
        if iterations > MAX_ITERATIONS:
            raise RequestError("iterations", f"{iterations} is more than {MAX_ITERATIONS} (resolution below "
                                             f"2^-{MAX_ITERATIONS} of max_radius)")
        set_(self, "iterations", iterations)
        r = self.max_radius
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (math.isfinite(r) and r > 0):
            raise RequestError("max_radius", f"must be a positive finite number, got {r!r}")
        set_(self, "max_radius", float(r))
        if not isinstance(self.strategy, str) or self.strategy not in STRATEGIES:
            raise RequestError("strategy", f"unknown strategy {self.strategy!r}; known: {list(STRATEGIES)}")
        set_(self, "seed", _int_at_least(self.seed, "seed", 0))
        if not isinstance(self.log_mode, str) or self.log_mode not in LOG_MODES:
            raise RequestError("log_mode", f"{self.log_mode!r} is not one of {list(LOG_MODES)}")
        c = self.confidence
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not 0 < c < 1:
            raise RequestError("confidence", f"must be a number in (0, 1), got {c!r}")
        for name in ("refine_budget", "verify_samples"):
            if getattr(self, name) is not None:
                set_(self, name, _int_at_least(getattr(self, name), name, 1))

    @property
    def resolution(self) -> float:
        """The bracket width after every iteration: ``max_radius * 2^-iterations``."""
        return self.max_radius * 2.0 ** -self.iterations

    @classmethod
    def for_experiment(cls, experiment: Experiment, **given) -> MinRadSettings:
        """The experiment's defaults (``minrad`` and ``log.mode``) with the ``given`` fields
        that are not None or "" applied; raises :class:`RequestError` naming the field (a
        bad default names its ``minrad.`` field of the experiment)."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(given) - names)
        if unknown:
            raise TypeError(f"unknown minRad setting(s) {unknown}; known: {sorted(names)}")
        cfg = experiment.minrad
        defaults = {"samples": cfg.samples, "iterations": cfg.iterations, "max_radius": cfg.max_radius,
                    "strategy": cfg.strategy, "seed": cfg.seed, "log_mode": experiment.log.mode}
        try:
            base = cls(**defaults)
        except RequestError as exc:
            where = "log.mode" if exc.field == "log_mode" else f"minrad.{exc.field}"
            raise ExperimentError(f"{experiment.name}: {where}: {str(exc).split(': ', 1)[1]}") from None
        return replace(base, **{k: v for k, v in given.items() if v is not None and not (isinstance(v, str) and not v)})


def request_experiment(experiment: str | Experiment, policy: LoadPolicy | None = None) -> Experiment:
    """The experiment a request names (a name from ``config/`` or a YAML path, loaded as
    ``policy`` allows: :mod:`..model.trust`), or the one given."""
    if isinstance(experiment, Experiment):
        return experiment
    if not isinstance(experiment, str) or not experiment:
        raise RequestError("experiment", "is empty; name one of the experiments in config/")
    try:
        return load_experiment(experiment, policy=policy)
    except ExperimentError as exc:
        raise RequestError("experiment", str(exc)) from None


def design_parameters(experiment: Experiment, parameters: Mapping[str, float] | None) -> dict[str, float]:
    """Every design parameter of the experiment: its defaults with ``parameters`` applied
    (unknown names and values out of bounds raise :class:`RequestError` naming ``parameters``)."""
    try:
        return experiment.parameters.resolve(dict(parameters or {}))
    except SpaceError as exc:
        raise RequestError("parameters", str(exc)) from None
    except (TypeError, ValueError) as exc:
        raise RequestError("parameters", f"expected a name -> number mapping, got {parameters!r} ({exc})") from None
