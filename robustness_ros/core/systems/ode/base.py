"""The base of the vectorised ODE reference systems: System + BatchSystem from an experiment.

A concrete system declares its settings, failure fields and disturbance kinds, its state
names and ``rhs(t, y)`` over a batch; this base validates the experiment against those
declarations, settles the undisturbed system onto its attractor (fixed point by
:class:`FixedPointDetector`, limit cycle by :func:`find_limit_cycle` with the experiment's
``attractor.period``), checks it is the expected one, and runs disturbed trials as one
batch until each is decided (:mod:`robustness_ros.core.recovery`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import numpy as np

from ...dynamics.attractors import Attractor, FixedPointDetector, check_expected, find_limit_cycle
from ...dynamics.recovery import FailurePredicate, RecoveryEvaluator, simulate_until_decided
from ...model.experiment import Experiment, ExperimentError
from ...model.options import Option, read_options
from ...model.spaces import SpaceError
from ...model.system import Trajectory, TrialResult
from .integrate import rk4_step

OFFSET_PREFIX = "offset:"
POLISH = 1e-4   # a settled fixed point is polished until rms(y') < POLISH * attractor.eps


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


class OdeSystem:
    """Base class of the ODE reference systems (System + BatchSystem).

    Subclasses set ``type_name``, ``settings_spec``, ``failure_spec`` and ``kinds``
    (disturbance kind -> what it does), define :meth:`configure` (state names from the
    settings), :meth:`rhs`, :meth:`initial_state` and, where needed, :meth:`apply_kind`
    and :meth:`predicates`. ``self.values`` holds the settings with the design parameters
    applied. Every kind ``offset:<state name>`` adds the disturbance to that state.
    """

    type_name = "ode"
    settings_spec: dict[str, Option] = {}
    failure_spec: dict[str, Option] = {}
    kinds: dict[str, str] = {}
    offset_kinds: dict[str, str] = {}       # kind -> state name it offsets
    state_names: list[str]
    position_names: list[str]
    velocity_names: list[str] | None = None  # None: velocity = rhs of the positions
    angular: Sequence[str] = ()              # coordinates compared modulo 2 pi (none by default)

    @classmethod
    def check(cls, experiment: Experiment) -> None:
        """Validate settings, failure options, kinds, parameters and attractor (no settling)."""
        cls(experiment, settle=False)

    @classmethod
    def from_experiment(cls, experiment: Experiment) -> OdeSystem:
        return cls(experiment)

    def __init__(self, experiment: Experiment, settle: bool = True):
        self.experiment = experiment
        self.space = experiment.space
        self.dt = experiment.system.dt
        self.t_max = experiment.system.t_max
        self.max_steps = int(round(self.t_max / self.dt))
        self.settings = read_options(experiment.system.settings, self.settings_spec, "system.settings")
        self.failure = read_options(experiment.failure, self.failure_spec, "failure")
        self.values = dict(self.settings)
        self.configure()
        self._check_kinds()
        self._check_parameters()
        self._check_attractor()
        self.warnings: list[str] = []
        self.attractor: Attractor | None = None
        self._settled_for: dict | None = None
        if settle:
            self.set_parameters(experiment.parameters.defaults())

    # ------------------------------------------------------------------ declarations

    def configure(self) -> None:
        """Set ``state_names``/``position_names`` (and ``velocity_names``) from ``self.settings``."""

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """``y'`` for states ``y`` ``(n, s)`` at time ``t`` with the current ``self.values``."""
        raise NotImplementedError

    def initial_state(self) -> np.ndarray:
        """Where settling starts, ``(s,)``."""
        return np.zeros(len(self.state_names))

    def predicates(self) -> list[FailurePredicate]:
        """Task-level failure tests for the current values (non-finite states are always failures)."""
        return []

    def apply_values(self) -> None:
        """Hook: cache derived constants after ``self.values`` changed."""

    def supports_kind(self, kind: str) -> bool:
        if kind.startswith(OFFSET_PREFIX):
            return kind[len(OFFSET_PREFIX):] in self.state_names
        return kind in self.kinds or kind in self.offset_kinds

    def apply_kind(self, kind: str, y: np.ndarray, values: np.ndarray, dim_index: int) -> None:
        """Apply disturbance ``values`` ``(n,)`` of ``kind`` to the trials' start states ``y``
        ``(n, s)`` in place. The base handles ``offset:<state>`` and ``offset_kinds``."""
        name = kind[len(OFFSET_PREFIX):] if kind.startswith(OFFSET_PREFIX) else self.offset_kinds.get(kind)
        if name is None:
            raise NotImplementedError(f"{type(self).__name__} declares kind {kind!r} but does not apply it")
        y[:, self.state_names.index(name)] += values

    # ------------------------------------------------------------------ validation

    def _check_kinds(self) -> None:
        for i, dim in enumerate(self.space.dimensions):
            if not self.supports_kind(dim.kind):
                known = sorted(set(self.kinds) | set(self.offset_kinds)) + [f"{OFFSET_PREFIX}<state>"]
                raise ExperimentError(f"disturbances[{i}].kind: {dim.kind!r} is not supported by system type "
                                      f"{self.type_name!r}; supported: {known}")

    def tunable(self) -> list[str]:
        """Settings a design parameter may set (the float ones)."""
        return [name for name, f in self.settings_spec.items() if f.kind is float]

    def _check_parameters(self) -> None:
        for i, p in enumerate(self.experiment.parameters.parameters):
            if p.name not in self.tunable():
                raise ExperimentError(f"parameters[{i}].name: {p.name!r} is not a setting of system type "
                                      f"{self.type_name!r}; tunable: {self.tunable()}")
            spec = self.settings_spec[p.name]
            if spec.positive and not p.lower > 0:
                raise ExperimentError(f"parameters[{i}].lower: {p.name} must be > 0, got {p.lower}")

    def _check_attractor(self) -> None:
        coords = list(self.experiment.attractor.coordinates) or list(self.state_names)
        for c in coords:
            if c not in self.state_names:
                raise ExperimentError(f"attractor.coordinates: {c!r} is not a state of system type "
                                      f"{self.type_name!r}; states: {self.state_names}")
        self.coordinates = coords
        self.tracked = np.array([self.state_names.index(c) for c in coords])
        expected = self.experiment.attractor.expected
        if expected is not None and len(expected) != len(coords):
            raise ExperimentError(f"attractor.expected: {len(expected)} values for {len(coords)} tracked "
                                  f"coordinates {coords}")
        if self.experiment.attractor.type != self.attractor_kind():
            raise ExperimentError(f"attractor.type: system type {self.type_name!r} has a "
                                  f"{self.attractor_kind()} attractor, not {self.experiment.attractor.type!r}")

    def attractor_kind(self) -> str:
        return "fixed_point"

    # ------------------------------------------------------------------ System API

    def set_parameters(self, values: Mapping[str, float]) -> None:
        """Apply design parameters (physical units) and re-settle onto the attractor."""
        try:
            resolved = self.experiment.parameters.resolve(values)
        except SpaceError as exc:
            raise ExperimentError(f"parameters: {exc}") from None
        if self._settled_for == resolved and self.attractor is not None:
            return
        self.values = {**self.settings, **resolved}
        self.apply_values()
        self.settle()
        self._settled_for = resolved

    def run_trial(self, disturbance: np.ndarray, record: bool = False) -> TrialResult:
        return self.run_batch(np.asarray(disturbance, dtype=float)[None, :], record=record)[0]

    def run_batch(self, disturbances: np.ndarray, record: bool = False) -> list[TrialResult]:
        """Simulate ``n`` disturbances ``(n, d)`` together; each trial stops when decided."""
        start = time.perf_counter()
        ds = np.atleast_2d(np.asarray(disturbances, dtype=float))
        if ds.ndim != 2 or ds.shape[1] != self.space.dim:
            raise ValueError(f"disturbances must have shape (n, {self.space.dim}) for {self.space.names}, "
                             f"got {np.shape(disturbances)}")
        n = ds.shape[0]
        if n == 0:
            return []
        y0 = np.repeat(self.start_state[None, :], n, axis=0)
        for j, dim in enumerate(self.space.dimensions):
            self.apply_kind(dim.kind, y0, ds[:, j], j)
        cfg = self.experiment.attractor
        evaluator = RecoveryEvaluator(self.attractor, cfg.eps, self.window_steps, self.dt, self.max_steps, n,
                                      self.predicates(), t0=self.start_time)
        t0, dt = self.start_time, self.dt
        history = simulate_until_decided(lambda k, y: rk4_step(self.rhs, t0 + k * dt, y, dt), y0, evaluator,
                                         lambda y: y[:, self.tracked], record=record)
        wall = (time.perf_counter() - start) / n
        results = []
        for i, out in enumerate(evaluator.outcomes()):
            traj = self._trajectory(history[: out.steps + 1, i]) if record else None
            results.append(TrialResult(recovered=out.recovered, reason=out.reason, sim_duration=out.sim_duration,
                                       wall_duration=wall, trajectory=traj,
                                       info={"distance": out.distance, "converged_step": out.converged_step}))
        return results

    # ------------------------------------------------------------------ settling

    @property
    def window_steps(self) -> int:
        return max(1, int(round(self.experiment.attractor.window / self.dt)))

    def _angular_mask(self) -> np.ndarray | None:
        mask = np.array([c in self.angular for c in self.coordinates])
        return mask if mask.any() else None

    def settle(self) -> None:
        """Find the undisturbed attractor; sets ``attractor``, ``start_state`` (full state at
        phase 0) and ``start_time``; ``warnings`` says (for this design only) if it is not the
        expected one."""
        self.warnings = []
        if self.attractor_kind() == "fixed_point":
            self._settle_fixed_point()
        else:
            self._settle_limit_cycle()
        cfg = self.experiment.attractor
        warning = check_expected(self.attractor, cfg.expected, cfg.expected_tolerance)
        if warning:
            self.warnings.append(f"{self.experiment.name}: {warning} (parameters {self._describe_values()})")

    def _describe_values(self) -> str:
        return ", ".join(f"{p}={self.values[p]:.4g}" for p in self.experiment.parameters.names) or "defaults"

    def _settle_steps(self) -> int:
        return int(round(self.experiment.attractor.settle_time / self.dt))

    def _settle_fixed_point(self) -> None:
        cfg = self.experiment.attractor
        det = FixedPointDetector(cfg.eps, self.window_steps)
        y = self.initial_state()[None, :].astype(float)
        tr = self.tracked
        f_prev = None
        for k in range(self._settle_steps() + 1):
            f = self.rhs(k * self.dt, y)[0]
            qdd = np.full(len(tr), np.inf) if f_prev is None else (f[tr] - f_prev[tr]) / self.dt
            if det.update(y[0, tr], f[tr], qdd):
                break
            f_prev = f
            y = rk4_step(self.rhs, k * self.dt, y, self.dt)
        else:
            raise ExperimentError(f"attractor.settle_time: no fixed point found within {cfg.settle_time} s "
                                  f"(eps {cfg.eps}, window {cfg.window} s) for {self._describe_values()}")
        # polish: keep settling (within settle_time) so trials start on the equilibrium itself,
        # not eps/stiffness away from it (that offset would shift a basin boundary)
        for j in range(k, self._settle_steps()):
            if _rms(self.rhs(j * self.dt, y)[0]) < POLISH * cfg.eps:
                break
            y = rk4_step(self.rhs, j * self.dt, y, self.dt)
        self.attractor = Attractor("fixed_point", list(self.coordinates), y[:, tr],
                                   found_at=det.step * self.dt, angular=self._angular_mask())
        self.start_state = y[0].copy()
        self.start_time = 0.0

    def _settle_limit_cycle(self) -> None:
        cfg = self.experiment.attractor
        m = int(round(cfg.period / self.dt))
        states = self._settle_record(self._settle_steps())
        tracked = states[:, self.tracked]
        n = find_limit_cycle(tracked, m, cfg.eps, self._angular_mask())
        if n is None:
            raise ExperimentError(f"attractor.settle_time: no limit cycle of period {cfg.period} s found within "
                                  f"{cfg.settle_time} s (eps {cfg.eps}) for {self._describe_values()}")
        # found at n; the reference is the last whole period recorded at the same phase (the
        # most settled one), so a trial converging to the true cycle gets within eps of it
        ref = n + m * ((states.shape[0] - 1 - m - n) // m)
        self.attractor = Attractor("limit_cycle", list(self.coordinates), tracked[ref:ref + m], period_steps=m,
                                   found_at=n * self.dt, angular=self._angular_mask(), info={"reference_at": ref * self.dt})
        self.start_state = states[ref].copy()
        self.start_time = ref * self.dt

    def _settle_record(self, steps: int) -> np.ndarray:
        """Undisturbed states over ``steps`` steps from :meth:`initial_state`: ``(steps + 1, s)``."""
        y = self.initial_state()[None, :].astype(float)
        out = np.empty((steps + 1, y.shape[1]))
        out[0] = y[0]
        for k in range(steps):
            y = rk4_step(self.rhs, k * self.dt, y, self.dt)
            out[k + 1] = y[0]
        return out

    # ------------------------------------------------------------------ trajectories

    def _trajectory(self, states: np.ndarray) -> Trajectory:
        t = np.arange(states.shape[0]) * self.dt
        pos_idx = [self.state_names.index(n) for n in self.position_names]
        if self.velocity_names is not None:
            vel = states[:, [self.state_names.index(n) for n in self.velocity_names]]
        else:
            vel = np.empty((states.shape[0], len(pos_idx)))
            for k in range(states.shape[0]):
                vel[k] = self.rhs(self.start_time + t[k], states[k:k + 1])[0, pos_idx]
        return Trajectory(t=t, names=list(self.position_names), position=states[:, pos_idx].copy(), velocity=vel)
