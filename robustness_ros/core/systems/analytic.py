"""``system.type: analytic_ellipsoid``: an instant system with a known minimal radius.

A trial recovers iff the physical disturbance lies in the axis-aligned ellipsoid
``sum((s_i / a_i)^2) <= 1``, so R* is known in closed form for any ``d`` (ground truth for
algorithm tests and benches; no dynamics, unlike the ODE ``ellipsoid`` system). In
normalised coordinates each orthant holds an ellipsoid with semi-axes ``a_i / c_i`` (``c_i``
the bound on that side), hence ``R* = min_i min_side a_i / |c_i|``.

Settings (``system.settings``):

- ``semi_axes``: ``a_i`` in physical units, one per disturbance dimension, or
  ``semi_axes_normalized``: ``a_i / upper_i`` (the normalised semi-axes for a symmetric D);
- ``cpu_time`` (s): pure-Python busy work per trial, a CPU-bound stand-in for a simulation;
- ``sleep`` (s): idle time per trial (for cancellation and timeout tests);
- ``batch`` (default true): offer the vectorised ``run_batch``.

A design parameter named ``scale``, if the experiment has one, multiplies every semi-axis,
so ``R*(scale) = scale * R*(1)`` (ground truth for optimisers).
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import numpy as np

from ..model.experiment import Experiment, ExperimentError
from ..model.spaces import DisturbanceSpace
from ..model.system import TrialResult


class AnalyticEllipsoid:
    """Recovers iff ``sum((s_i / (scale * a_i))^2) <= 1`` (physical units)."""

    def __init__(self, space: DisturbanceSpace, semi_axes, *, cpu_time: float = 0.0, sleep: float = 0.0,
                 batch: bool = True):
        self.space = space
        self.semi_axes = np.asarray(semi_axes, dtype=float)
        if self.semi_axes.shape != (space.dim,) or not np.all(self.semi_axes > 0):
            raise ValueError(f"semi_axes must be {space.dim} positive numbers, got {semi_axes!r}")
        self.cpu_time = float(cpu_time)
        self.sleep = float(sleep)
        self.scale = 1.0
        if not batch:
            self.run_batch = None

    @classmethod
    def check(cls, experiment: Experiment) -> None:
        """Validate ``system.settings`` (building is instant)."""
        from_experiment(experiment)

    @classmethod
    def from_experiment(cls, experiment: Experiment) -> AnalyticEllipsoid:
        return from_experiment(experiment)

    def set_parameters(self, values: Mapping[str, float]) -> None:
        self.scale = float(values.get("scale", 1.0))

    def exact_min_radius(self) -> float:
        """R* in normalised units, from the closed form."""
        a = self.scale * self.semi_axes
        radii = [a[i] / abs(bound) for i, dim in enumerate(self.space.dimensions)
                 for bound in (dim.lower, dim.upper) if bound != 0]
        return float(min(radii))

    def _inside(self, s: np.ndarray) -> np.ndarray:
        return np.sum((np.asarray(s, dtype=float) / (self.scale * self.semi_axes)) ** 2, axis=-1) <= 1.0

    def _work(self, n: int) -> None:
        if self.sleep:
            time.sleep(self.sleep * n)
        if self.cpu_time:
            end = time.process_time() + self.cpu_time * n
            x = 0
            while time.process_time() < end:
                for i in range(2000):
                    x += i * i
        return None

    def run_trial(self, disturbance: np.ndarray, record: bool = False) -> TrialResult:
        start = time.perf_counter()
        self._work(1)
        ok = bool(self._inside(disturbance))
        return TrialResult(recovered=ok, reason="" if ok else "outside_ellipsoid", sim_duration=0.0,
                           wall_duration=time.perf_counter() - start)

    def run_batch(self, disturbances: np.ndarray, record: bool = False) -> list[TrialResult]:  # noqa: F811
        self._work(len(disturbances))
        return [TrialResult(recovered=bool(ok), reason="" if ok else "outside_ellipsoid")
                for ok in self._inside(disturbances)]


def _number(settings: dict, key: str, default: float) -> float:
    value = settings.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0:
        raise ExperimentError(f"system.settings.{key}: expected a number >= 0, got {value!r}")
    return float(value)


def from_experiment(experiment: Experiment) -> AnalyticEllipsoid:
    """The system of ``system.type: analytic_ellipsoid`` (errors name the settings field)."""
    settings = dict(experiment.system.settings)
    space = experiment.space
    known = {"semi_axes", "semi_axes_normalized", "cpu_time", "sleep", "batch"}
    unknown = set(settings) - known
    if unknown:
        raise ExperimentError(f"system.settings: unknown field(s) {sorted(unknown)}; allowed: {sorted(known)}")
    if ("semi_axes" in settings) == ("semi_axes_normalized" in settings):
        raise ExperimentError("system.settings: give exactly one of semi_axes, semi_axes_normalized")
    key = "semi_axes" if "semi_axes" in settings else "semi_axes_normalized"
    axes = settings[key]
    if not isinstance(axes, list) or len(axes) != space.dim or not all(
            isinstance(a, (int, float)) and not isinstance(a, bool) and a > 0 for a in axes):
        raise ExperimentError(f"system.settings.{key}: expected {space.dim} positive numbers "
                              f"(one per disturbance: {', '.join(space.names)}), got {axes!r}")
    axes = np.asarray(axes, dtype=float)
    if key == "semi_axes_normalized":
        axes = axes * np.array([max(abs(d.lower), abs(d.upper)) for d in space.dimensions])
    batch = settings.get("batch", True)
    if not isinstance(batch, bool):
        raise ExperimentError(f"system.settings.batch: expected true or false, got {batch!r}")
    return AnalyticEllipsoid(space, axes, cpu_time=_number(settings, "cpu_time", 0.0),
                             sleep=_number(settings, "sleep", 0.0), batch=batch)
