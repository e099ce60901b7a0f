"""``system.type: test.faulty_system:FaultySystem``: a fault-injection system for tests of the pool, minRad and servers.

It behaves like ``analytic_ellipsoid`` (recovers inside an ellipsoid, R* known in closed
form) except that every trial with normalised radius ``|u| >= fault_from`` misbehaves the
way a broken simulation can. The expected minRad result is therefore the one of the same
experiment with ``fault: fail`` (a plain failure there): R* = min(ellipsoid R*, fault_from).

Settings (``system.settings``), besides the ellipsoid's ``semi_axes`` /
``semi_axes_normalized`` and ``sleep``:

- ``fault``: what a faulty trial does:
  ``fail`` (an ordinary failure, the reference), ``nan`` (returns NaN), ``inf`` (returns
  infinity: not a boolean), ``raise`` (raises RuntimeError), ``blowup`` (integrates
  x' = x^2 until the state overflows, with floating-point errors raised), ``hang`` (sleeps
  for an hour: only a trial timeout ends it), ``kill`` (SIGKILLs its own process),
  ``segfault`` (SIGSEGV to its own process);
- ``fault_from``: the normalised radius at and beyond which trials fault (default 0).

Never use it for measurements: it exists so tests can cause faults for real.
"""

from __future__ import annotations

import copy
import os
import signal
import time
from collections.abc import Mapping

import numpy as np

from robustness_ros.core.model.experiment import Experiment, ExperimentError, parse_experiment
from robustness_ros.core.model.system import TrialResult
from robustness_ros.core.systems import analytic

FAULTS = ("fail", "nan", "inf", "raise", "blowup", "hang", "kill", "segfault")


def _blow_up() -> float:
    """Explicit Euler on x' = x^2 from x = 1: finite-time blow-up, overflow raises."""
    x = np.float64(1.0)
    with np.errstate(over="raise", invalid="raise"):
        for _ in range(10_000):
            x = x + 0.1 * x * x
    return float(x)


class FaultySystem:
    """An analytic ellipsoid whose trials at ``|u| >= fault_from`` misbehave (``fault``)."""

    run_batch = None  # one trial at a time, so each fault happens where it is asked for

    def __init__(self, base: analytic.AnalyticEllipsoid, fault: str, fault_from: float):
        self.base = base
        self.space = base.space
        self.fault = fault
        self.fault_from = fault_from

    @classmethod
    def check(cls, experiment: Experiment) -> None:
        from_experiment(experiment)

    @classmethod
    def from_experiment(cls, experiment: Experiment) -> FaultySystem:
        return from_experiment(experiment)

    def set_parameters(self, values: Mapping[str, float]) -> None:
        self.base.set_parameters(values)

    def exact_min_radius(self) -> float:
        return min(self.base.exact_min_radius(), self.fault_from)

    def run_trial(self, disturbance: np.ndarray, record: bool = False):
        u = self.space.to_normalized(np.asarray(disturbance, dtype=float))
        if float(np.linalg.norm(u)) < self.fault_from - 1e-12:
            return self.base.run_trial(disturbance, record)
        fault = self.fault
        if fault == "fail":
            return TrialResult.failure("injected_fault")
        if fault == "nan":
            return float("nan")
        if fault == "inf":
            return TrialResult(recovered=float("inf"))
        if fault == "raise":
            raise RuntimeError(f"injected fault at |u| = {np.linalg.norm(u):.3g}")
        if fault == "blowup":
            return TrialResult(recovered=abs(_blow_up()) < 1e3)
        if fault == "hang":
            time.sleep(3600)
        if fault == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
        if fault == "segfault":
            os.kill(os.getpid(), signal.SIGSEGV)
        time.sleep(1.0)  # a signal is asynchronous: do not return before it lands
        return TrialResult.failure("fault_not_delivered")


def from_experiment(experiment: Experiment) -> FaultySystem:
    """Builder of the fault-injection system (``system.type: test.faulty_system:FaultySystem``)."""
    settings = dict(experiment.system.settings)
    fault = settings.pop("fault", "fail")
    if fault not in FAULTS:
        raise ExperimentError(f"system.settings.fault: {fault!r} is not one of {list(FAULTS)}")
    fault_from = settings.pop("fault_from", 0.0)
    if isinstance(fault_from, bool) or not isinstance(fault_from, (int, float)) or not 0 <= fault_from < 1e6:
        raise ExperimentError(f"system.settings.fault_from: expected a number >= 0, got {fault_from!r}")
    raw = copy.deepcopy(experiment.raw)
    raw["system"] = {**raw["system"], "type": "analytic_ellipsoid", "settings": {**settings, "batch": False}}
    base = analytic.from_experiment(parse_experiment(raw, source=experiment.source))
    return FaultySystem(base, fault, float(fault_from))
