"""System factories: picklable recipes that build a system inside a worker.

A factory is called with no arguments and returns a system; its ``key`` names the system it
builds, so a worker builds each system once and a pool sends each factory to a worker once.
Any picklable callable with a ``key`` will do; these cover experiments and plain functions.
A factory with a ``within(cache)`` method instead builds a system over the worker's cached
ones (:class:`ProbeFactory`: the attractor check's probes on the run's own system).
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


class ProbeSystem:
    """The probe trials (``system.probe(disturbances, times)``: :mod:`~..dynamics.probes`) of
    the system ``base`` builds, taken from the worker's cache so no second world is built and
    the cache knows which design it holds. A system without ``probe`` runs ordinary trials
    (their results carry no ``peaks``: the check falls back to recovery)."""

    def __init__(self, cache, base, times):
        self._cache, self._base, self.times = cache, base, tuple(times)
        self.system = cache.build(base.key, base)
        self.space = getattr(self.system, "space", None)
        if getattr(self.system, "run_batch", None) is None:
            self.run_batch = None  # one by one, as the base system runs

    @property
    def warnings(self) -> list[str]:
        return list(getattr(self.system, "warnings", None) or [])

    def set_parameters(self, values: Mapping[str, float]) -> None:
        self.system = self._cache.get(self._base.key, self._base, values)

    def run_trial(self, disturbance: np.ndarray, record: bool = False) -> TrialResult:
        return self._probe(np.asarray(disturbance, dtype=float)[None, :])[0]

    def run_batch(self, disturbances: np.ndarray, record: bool = False) -> list[TrialResult]:  # noqa: F811
        return self._probe(np.atleast_2d(np.asarray(disturbances, dtype=float)))

    def _probe(self, disturbances: np.ndarray) -> list[TrialResult]:
        probe = getattr(self.system, "probe", None)
        if probe is None:
            return [as_trial_result(self.system.run_trial(d)) for d in disturbances]
        return list(probe(disturbances, self.times))


class ProbeFactory:
    """Picklable recipe for the :class:`ProbeSystem` over ``base``'s system, probing up to
    the last of ``times`` (seconds)."""

    def __init__(self, base, times):
        self.base = base
        self.times = tuple(float(t) for t in times)
        self.key = ("probe", base.key, self.times)

    def within(self, cache) -> ProbeSystem:
        return ProbeSystem(cache, self.base, self.times)
