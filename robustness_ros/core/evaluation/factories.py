"""System factories: picklable recipes that build a system inside a worker.

A factory is called with no arguments and returns a system; its ``key`` names the system it
builds, so a worker builds each system once and a pool sends each factory to a worker once.
Any picklable callable with a ``key`` will do; these two cover experiments and plain functions.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Mapping

import numpy as np

from ..model.system import TrialResult
from ..systems.registry import build_system, check_system
from .trials import as_trial_result


class ExperimentSystemFactory:
    """Builds the system of a validated experiment: the experiment object travels to the
    worker whole (overrides and all), so it is validated once, in the caller (its system's
    own options too: :func:`~..systems.registry.check_system`, an ``ExperimentError`` naming
    the field), never again."""

    def __init__(self, experiment):
        import yaml

        check_system(experiment)
        self.experiment = experiment
        self.key = ("experiment", yaml.safe_dump(experiment.raw, sort_keys=True))

    @classmethod
    def from_experiment(cls, experiment) -> ExperimentSystemFactory:
        return cls(experiment)

    @classmethod
    def from_name(cls, name_or_path: str, overrides: Mapping | None = None) -> ExperimentSystemFactory:
        from ..model.experiment import load_experiment

        return cls(load_experiment(name_or_path, overrides))

    def __call__(self):
        return build_system(self.experiment)


class CallableSystem:
    """A :class:`~robustness_ros.core.model.system.System` around a plain function:
    ``recovers(s) -> bool`` per physical disturbance, or ``batch(S) -> bool array`` for
    ``(n, d)`` disturbances (then it is also a BatchSystem)."""

    def __init__(self, space, recovers: Callable | None = None, batch: Callable | None = None):
        if recovers is None and batch is None:
            raise ValueError("CallableSystem needs recovers= or batch=")
        self.space = space
        self._recovers = recovers
        self._batch = batch
        if batch is None:
            self.run_batch = None  # not a BatchSystem: the pool runs trials one by one

    def set_parameters(self, values: Mapping[str, float]) -> None:
        """A plain function has no design parameters."""

    def run_trial(self, disturbance: np.ndarray, record: bool = False) -> TrialResult:
        if self._recovers is None:
            return self.run_batch(np.asarray(disturbance, dtype=float)[None, :])[0]
        return as_trial_result(self._recovers(np.asarray(disturbance, dtype=float)))

    def run_batch(self, disturbances: np.ndarray, record: bool = False) -> list[TrialResult]:  # noqa: F811
        out = np.asarray(self._batch(np.asarray(disturbances, dtype=float)))
        if out.shape != (len(disturbances),):
            raise ValueError(f"batch function returned shape {out.shape}, expected ({len(disturbances)},)")
        return [as_trial_result(v) for v in out]


class CallableSystemFactory:
    """Picklable recipe for a :class:`CallableSystem` (the functions must be picklable,
    i.e. module-level, for a process pool)."""

    def __init__(self, space, recovers: Callable | None = None, batch: Callable | None = None):
        self.space = space
        self.recovers = recovers
        self.batch = batch
        self.key = ("callable", uuid.uuid4().hex)

    def __call__(self) -> CallableSystem:
        return CallableSystem(self.space, self.recovers, self.batch)
