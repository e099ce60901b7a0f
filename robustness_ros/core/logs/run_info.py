"""The run info: what a log says about the run that wrote it.

A plain dict (:func:`make_run_info`) so callers can add to it; the writer turns it into
the ``/run_info`` message (:func:`run_info_message`), the first message of every log.
Keys: ``experiment``, ``experiment_yaml`` (the resolved experiment), ``parameters`` (design
parameters, physical units), ``seed``, ``package_version``, ``command``, ``warnings``
(what the system found wrong with its settled state before the run started) and
``disturbance_names`` (the names of the disturbance dimensions, written with every trial
and disturbance; not part of the ``/run_info`` message, whose experiment YAML has them).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from typing import Any

from ..version import __version__
from .cdr import header


def make_run_info(experiment: Any = None, *, parameters: Mapping[str, float] | None = None, seed: int | None = None,
                  command: str | Sequence[str] | None = None, **extra) -> dict:
    """A run-info dict for :class:`~robustness_ros.core.logs.writer.RunLog` from an
    :class:`~robustness_ros.core.model.experiment.Experiment` (name, resolved YAML, minrad
    seed, disturbance names) or an experiment name, plus the design parameters and the
    command line (default ``sys.argv``); ``extra`` keys are added as given."""
    info: dict[str, Any] = {"experiment": "", "experiment_yaml": "", "parameters": {}, "seed": 0,
                            "package_version": __version__, "command": "", "disturbance_names": []}
    if isinstance(experiment, str):
        info["experiment"] = experiment
    elif experiment is not None:
        info["experiment"] = experiment.name
        info["experiment_yaml"] = experiment.to_yaml()
        info["seed"] = experiment.minrad.seed
        info["disturbance_names"] = list(experiment.space.names)
    if parameters is not None:
        info["parameters"] = dict(parameters)
    if seed is not None:
        info["seed"] = int(seed)
    if command is None:
        command = sys.argv
    info["command"] = command if isinstance(command, str) else " ".join(str(c) for c in command)
    info.update(extra)
    return info


def run_info_message(info: Mapping[str, Any], log_time: int) -> dict:
    """The ``robustness_interfaces/RunInfo`` message (as a dict) of a run-info dict."""
    params = info.get("parameters") or {}
    names = list(info.get("parameter_names") or params.keys())
    values = list(info.get("parameter_values") or [params[k] for k in names])
    if len(names) != len(values):
        raise ValueError(f"run_info: {len(names)} parameter names but {len(values)} values")
    return {
        "header": header(log_time, "run"),
        "experiment": str(info.get("experiment", "")),
        "experiment_yaml": str(info.get("experiment_yaml", "")),
        "parameter_names": [str(n) for n in names],
        "parameter_values": [float(v) for v in values],
        "seed": int(info.get("seed", 0)),
        "package_version": str(info.get("package_version") or __version__),
        "command": str(info.get("command", "")),
        "warnings": [str(w) for w in info.get("warnings") or []],
    }
