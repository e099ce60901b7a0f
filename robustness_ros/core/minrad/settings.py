"""A minRad request: the experiment it names, its design and its settings, each checked once.

A goal, a CLI command and a Python call all name an experiment plus optional overrides.
:func:`request_experiment` loads the experiment, :func:`design_parameters` resolves the design,
and :class:`MinRadSettings` (the settings table, ``core/model/minrad_settings.py``) fills what
was not given from the experiment. Every invalid value raises a :class:`RequestError` naming its
field (``samples``, ``strategy``, ``parameters`` ...), so the ROS server and the CLI reject bad
input with the same words, before any simulation or log exists.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..model.experiment import Experiment, ExperimentError, load_experiment
from ..model.minrad_settings import MinRadSettings
from ..model.options import RequestError
from ..model.spaces import SpaceError

__all__ = ["MinRadError", "MinRadSettings", "RequestError", "design_parameters", "request_experiment"]

MinRadError = RequestError  # the name the Python API has always raised


def request_experiment(experiment: str | Experiment) -> Experiment:
    """The experiment a request names (a name from ``config/`` or a YAML path), or the one given."""
    if isinstance(experiment, Experiment):
        return experiment
    if not isinstance(experiment, str) or not experiment:
        raise RequestError("experiment", "is empty; name one of the experiments in config/")
    try:
        return load_experiment(experiment)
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
