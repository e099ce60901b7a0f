"""Running trials safely inside a worker, the same for every backend.

A :class:`Task` is what the dispatcher sends a worker: some trials of one evaluate call.
A :class:`TrialRunner` is a worker's state: it builds a system once per factory key, applies
design parameters only when they change, and runs a task's trials so that a trial that
raises or returns something other than a boolean is a failure with a reason, not a crash.
"""

from __future__ import annotations

import math
import pickle
import time
from collections.abc import Hashable, Mapping
from dataclasses import dataclass

import numpy as np

from ..model.system import TrialResult
from ..model.trial_batch import TrialBatch
from .contract import PoolError


def as_trial_result(value) -> TrialResult:
    """Normalise what a system returned: a TrialResult or a boolean; NaN and anything else
    count as failures with a reason."""
    if isinstance(value, TrialResult):
        if isinstance(value.recovered, (bool, np.bool_)):
            value.recovered = bool(value.recovered)
            return value
        value = value.recovered
    if isinstance(value, (bool, np.bool_)):
        return TrialResult(recovered=bool(value))
    if isinstance(value, (float, np.floating)) and math.isnan(value):
        return TrialResult.failure("nan")
    return TrialResult.failure(f"invalid_result: {value!r:.60}")


def exception_reason(exc: BaseException) -> str:
    """The failure reason of a trial that raised ``exc``."""
    return f"exception: {type(exc).__name__}: {exc}"[:300]


def portable_error(exc: BaseException) -> BaseException:
    """``exc`` if it can travel back to the caller (pickle), else a PoolError naming it, so
    the caller re-raises the original error where it can (an ExperimentError names its field)."""
    try:
        pickle.dumps(exc)
        return exc
    except Exception:
        return PoolError(exception_reason(exc))


def is_batch(system) -> bool:
    """The system simulates many disturbances at once (``run_batch``)."""
    return getattr(system, "run_batch", None) is not None


class SystemCache:
    """Systems by factory key, with the design parameters last applied to each."""

    def __init__(self):
        self._systems: dict = {}
        self._params: dict = {}

    def build(self, key, factory):
        """The system of ``key``, built on first use (its parameters as they are); a factory
        with ``within`` builds it over this cache's systems (``factories.ProbeFactory``)."""
        if key not in self._systems:
            within = getattr(factory, "within", None)
            self._systems[key] = within(self) if within is not None else factory()
        return self._systems[key]

    def get(self, key, factory, parameters: Mapping[str, float] | None):
        """The system of ``key`` with ``parameters`` applied. One built ``within`` the cache
        shares another's system, which other keys' tasks may have set to another design since:
        it is always handed its parameters (its base skips them when it holds them already)."""
        system = self.build(key, factory)
        params = dict(parameters or {})
        if self._params.get(key) != params or getattr(factory, "within", None) is not None:
            self._params.pop(key, None)  # a design that fails to apply is applied again next time
            system.set_parameters(params)
            self._params[key] = params
        return system


def run_one(system, disturbance: np.ndarray, record: bool) -> TrialResult:
    """Run one trial; exceptions and bad return values become failures with a reason."""
    start = time.perf_counter()
    try:
        result = as_trial_result(system.run_trial(np.asarray(disturbance, dtype=float), record))
    except Exception as exc:  # a faulty trial is a failed trial, not a crashed run
        result = TrialResult.failure(exception_reason(exc))
    if not result.wall_duration:
        result.wall_duration = time.perf_counter() - start
    return result


def run_many(system, disturbances: np.ndarray, record: bool) -> list[TrialResult] | TrialBatch:
    """Run a batch with ``run_batch`` when the system has one, else trial by trial; a batch
    that raises or returns the wrong count falls back to single trials (same outcomes). A
    :class:`TrialBatch` comes back as it is (its outcomes are booleans by construction)."""
    batch = getattr(system, "run_batch", None)
    if batch is not None and len(disturbances) > 1:
        start = time.perf_counter()
        try:
            results = batch(np.asarray(disturbances, dtype=float), record)
            if isinstance(results, TrialBatch) and len(results) == len(disturbances):
                results.set_wall((time.perf_counter() - start) / len(results))
                return results
            results = [as_trial_result(r) for r in results]
            if len(results) == len(disturbances):
                wall = (time.perf_counter() - start) / len(results)
                for r in results:
                    r.wall_duration = r.wall_duration or wall
                return results
        except Exception:
            pass
    return [run_one(system, s, record) for s in disturbances]


@dataclass
class Task:
    """Trials of one evaluate call for one worker: a single trial, or a chunk of a
    BatchSystem's trials. ``factory`` is ``None`` when the worker already holds the one
    of ``key`` (a factory is sent to a worker once)."""

    id: int
    key: Hashable
    factory: object | None
    parameters: dict
    disturbances: np.ndarray  # (k, d) physical
    record: bool


class TrialRunner:
    """A worker's state and its two steps: ``prepare`` a task's system (may raise: the
    caller re-raises it), then ``run`` its trials (never raises for a faulty trial)."""

    def __init__(self):
        self._cache = SystemCache()
        self._factories: dict = {}
        self._prepared: tuple | None = None  # (task id, its system)

    def system(self, key, factory, parameters: Mapping[str, float] | None):
        """The system of ``key`` (built on first use) with ``parameters`` applied."""
        if factory is not None:
            self._factories[key] = factory
        return self._cache.get(key, self._factories[key], parameters)

    def build(self, key, factory):
        """The system of ``key``, built on first use, without applying parameters."""
        self._factories[key] = factory
        return self._cache.build(key, factory)

    def prepare(self, task: Task) -> None:
        self._prepared = None
        self._prepared = (task.id, self.system(task.key, task.factory, task.parameters))

    def is_prepared(self, task: Task) -> bool:
        return self._prepared is not None and self._prepared[0] == task.id

    def run(self, task: Task) -> tuple[list[TrialResult] | TrialBatch, bool]:
        """The results of a prepared task in order, and whether its system runs vectorised batches."""
        system = self._prepared[1] if self.is_prepared(task) else self.system(task.key, task.factory, task.parameters)
        if len(task.disturbances) == 1:
            results = [run_one(system, task.disturbances[0], task.record)]
        else:
            results = run_many(system, task.disturbances, task.record)
        return with_system_warnings(results, system), is_batch(system)


def with_system_warnings(results, system):
    """Attach what the system found wrong with its settled state (e.g. not the expected
    attractor) to every result, so the caller, not only the worker, knows it."""
    warnings = list(getattr(system, "warnings", None) or [])
    if warnings and isinstance(results, TrialBatch):
        results.share("system_warnings", warnings)
    elif warnings:
        for r in results:
            r.info["system_warnings"] = warnings
    return results


def system_warnings(results) -> list[str]:
    """The distinct warnings systems attached to ``results`` (:func:`with_system_warnings`),
    in order of appearance."""
    seen: dict[str, None] = {}
    for r in results:
        for w in r.info.get("system_warnings", ()):
            seen.setdefault(str(w), None)
    return list(seen)
