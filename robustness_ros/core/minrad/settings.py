"""Requests: what a MinRad goal or a CLI command asks for, validated against an experiment.

Goals, CLI flags and Python calls all name an experiment plus optional overrides (design
parameters, samples, iterations, ...). ``resolve_minrad`` turns that into complete settings
or raises :class:`RequestError` naming the field, so the ROS server and the CLI reject bad
input with the same words and no simulation is started for it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ..model.experiment import LOG_MODES, Experiment, ExperimentError, load_experiment
from ..model.spaces import SpaceError


class RequestError(ValueError):
    """A request field is invalid; ``field`` names it (e.g. ``samples``)."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"{field_name}: {message}")
        self.field = field_name


@dataclass(frozen=True)
class MinRadSettings:
    """A complete, validated minRad request."""

    experiment: Experiment
    parameters: dict[str, float]
    samples: int
    iterations: int
    max_radius: float
    strategy: str
    seed: int
    log_mode: str
    warnings: list[str] = field(default_factory=list)


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise RequestError(name, f"must be a positive integer, got {value!r}")
    return value


def resolve_minrad(
    experiment: str | Experiment,
    parameters: Mapping[str, float] | None = None,
    *,
    samples: int | None = None,
    iterations: int | None = None,
    max_radius: float | None = None,
    strategy: str | None = None,
    seed: int | None = None,
    log_mode: str | None = None,
    strategies: tuple[str, ...] | None = None,
) -> MinRadSettings:
    """Validate a request; ``None`` fields take the experiment's defaults."""
    if isinstance(experiment, Experiment):
        exp = experiment
    else:
        if not isinstance(experiment, str) or not experiment:
            raise RequestError("experiment", "is empty; name one of the experiments in config/")
        try:
            exp = load_experiment(experiment)
        except ExperimentError as exc:
            raise RequestError("experiment", str(exc)) from None
    try:
        params = exp.parameters.resolve(dict(parameters or {}))
    except SpaceError as exc:
        raise RequestError("parameters", str(exc)) from None
    samples = exp.minrad.samples if samples is None else _positive_int(samples, "samples")
    iterations = exp.minrad.iterations if iterations is None else _positive_int(iterations, "iterations")
    if iterations > 40:
        raise RequestError("iterations", f"{iterations} is more than 40 (resolution below 1e-12 of max_radius)")
    if max_radius is None:
        max_radius = exp.minrad.max_radius
    elif isinstance(max_radius, bool) or not isinstance(max_radius, (int, float)) or not max_radius > 0 \
            or max_radius != max_radius or max_radius == float("inf"):
        raise RequestError("max_radius", f"must be a positive finite number, got {max_radius!r}")
    strategy = strategy or exp.minrad.strategy
    if strategies is not None and strategy not in strategies:
        raise RequestError("strategy", f"unknown strategy {strategy!r}; known: {list(strategies)}")
    if seed is None:
        seed = exp.minrad.seed
    elif isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise RequestError("seed", f"must be an integer >= 0, got {seed!r}")
    log_mode = log_mode or exp.log.mode
    if log_mode not in LOG_MODES:
        raise RequestError("log_mode", f"{log_mode!r} is not one of {list(LOG_MODES)}")
    return MinRadSettings(exp, params, samples, iterations, float(max_radius), strategy, seed, log_mode)
