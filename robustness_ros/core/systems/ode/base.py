"""The base of the ODE reference systems: System + BatchSystem from an experiment, compiled.

A concrete system is one file: its settings, failure options and disturbance kinds, its state
names, and two module-level ``@njit`` functions, ``rhs(t, y, p, out)`` (writes ``y'``) and
``predicates(t, y, p) -> int`` (0, or ``j`` when the ``j``-th of its ``reasons`` fired), with
``p = self.pack()`` the constants they read. This base validates the experiment against those
declarations, settles the undisturbed system onto its attractor and runs disturbed trials,
all through the system's compiled entry points (:mod:`.compiled`): RK4, the shared recovery
rule (:mod:`robustness_ros.core.dynamics.recovery`) and fixed-point detection
(:mod:`robustness_ros.core.dynamics.fixed_point`) in one compiled loop per trial.

Attractors: a fixed point; a driven limit cycle of period ``attractor.period`` whose phase 0
is pinned to the forcing (trials start at ``t = 0 mod T``, so the forcing phase a disturbance
meets does not move with dt, eps or the design parameters); or, with ``section`` set, an
autonomous cycle found on the Poincare section ``state[section] = 0`` crossed upward and
compared phase-free. ``attractor.phases`` (fractions of the period, default [0]) lists the
phases a cycle is disturbed at: each disturbance runs once per phase and recovers only if it
does at every one, so minRad measures the minimum of R* over those phases (the failing set is
the union of the phases' failing sets).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import numpy as np

from ...dynamics.attractors import Attractor
from ...dynamics.probes import probe_marks, probe_result
from ...dynamics.recovery import FAILED, RECOVERED, reason
from ...model.experiment import Experiment, ExperimentError
from ...model.options import Option, RequestError, read_options
from ...model.system import Trajectory, TrialResult
from ...model.trial_batch import TrialBatch
from .compiled import Kernels, kernels_for
from .settling import Settling

OFFSET_PREFIX = "offset:"


class OdeSystem(Settling):
    """Base class of the ODE reference systems (System + BatchSystem).

    Subclasses set ``type_name``, ``settings_spec``, ``failure_spec``, ``kinds`` (disturbance
    kind -> what it does), ``rhs`` and ``predicates`` (``staticmethod`` of module-level
    ``@njit`` functions) with their ``reasons``, and define :meth:`pack`; where needed
    :meth:`configure` (state names from the settings), :meth:`initial_state`,
    :meth:`apply_kind` and :meth:`apply_values`. ``self.values`` holds the settings with the
    design parameters applied. Every kind ``offset:<state name>`` adds the disturbance to
    that state.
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
    rhs = None                               # staticmethod(@njit rhs(t, y, p, out))
    predicates = None                        # staticmethod(@njit predicates(t, y, p) -> int)
    reasons: tuple[str, ...] = ()            # predicates() == j -> reasons[j - 1]
    section: str | None = None               # autonomous cycle: the Poincare section's state
    kernel_sources: tuple[str, ...] = ()     # further files rhs / predicates are compiled from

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
        self.decimation = experiment.log.decimation
        self.max_record = experiment.log.max_steps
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
        self._kernels: Kernels | None = None
        if settle:
            self.set_parameters(experiment.design())

    # ------------------------------------------------------------------ declarations

    def configure(self) -> None:
        """Set ``state_names``/``position_names`` (and ``velocity_names``) from ``self.settings``."""

    def pack(self) -> np.ndarray:
        """The constants ``rhs`` and ``predicates`` read (float64), from ``self.values`` and
        ``self.failure``."""
        raise NotImplementedError

    def initial_state(self) -> np.ndarray:
        """Where settling starts, ``(s,)``."""
        return np.zeros(len(self.state_names))

    def apply_values(self) -> None:
        """Hook: derived values after ``self.values`` changed (before :meth:`pack`)."""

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

    def apply_disturbance(self, y: np.ndarray, disturbances: np.ndarray) -> None:
        """Apply physical disturbances ``(n, d)`` to start states ``y`` ``(n, s)``, kind by kind."""
        for j, dim in enumerate(self.space.dimensions):
            self.apply_kind(dim.kind, y, disturbances[:, j], j)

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
        self.tracked_index = np.array([self.state_names.index(c) for c in coords], dtype=np.int64)
        expected = self.experiment.attractor.expected
        if expected is not None and len(expected) != len(coords):
            raise ExperimentError(f"attractor.expected: {len(expected)} values for {len(coords)} tracked "
                                  f"coordinates {coords}")
        if self.experiment.attractor.type != self.attractor_kind():
            raise ExperimentError(f"attractor.type: system type {self.type_name!r} has a "
                                  f"{self.attractor_kind()} attractor, not {self.experiment.attractor.type!r}")

    def attractor_kind(self) -> str:
        return "fixed_point"

    @property
    def kernels(self) -> Kernels:
        """The compiled entry points of this system's ``rhs`` and ``predicates``."""
        if self._kernels is None:
            self._kernels = kernels_for(type(self).rhs, type(self).predicates, type(self).__name__,
                                        self.kernel_sources)
        return self._kernels

    # ------------------------------------------------------------------ System API

    def set_parameters(self, values: Mapping[str, float]) -> None:
        """Apply design parameters (physical units) and re-settle onto the attractor."""
        try:
            resolved = self.experiment.design(values)
        except RequestError as exc:
            raise ExperimentError(str(exc)) from None
        if self._settled_for == resolved and self.attractor is not None:
            return
        self._settled_for = None  # until it settles: a design that cannot settle must not look applied
        self.values = {**self.settings, **resolved}
        self.apply_values()
        self.p = np.ascontiguousarray(self.pack(), dtype=np.float64)
        self.settle()
        self.warnings += self.experiment.design_warnings
        self._settled_for = resolved

    def run_trial(self, disturbance: np.ndarray, record: bool = False) -> TrialResult:
        return self._run(np.asarray(disturbance, dtype=float)[None, :], record, as_batch=False)[0]

    def run_batch(self, disturbances: np.ndarray, record: bool = False) -> TrialBatch | list[TrialResult]:
        """Simulate ``n`` disturbances ``(n, d)``, each until it is decided (compiled); the
        outcomes as arrays (a :class:`TrialBatch`), as records when ``record`` (trajectories)."""
        return self._run(disturbances, record, as_batch=not record)

    def _run(self, disturbances, record: bool, as_batch: bool):
        start = time.perf_counter()
        ds = np.atleast_2d(np.asarray(disturbances, dtype=float))
        if ds.ndim != 2 or ds.shape[1] != self.space.dim:
            raise ValueError(f"disturbances must have shape (n, {self.space.dim}) for {self.space.names}, "
                             f"got {np.shape(disturbances)}")
        n = ds.shape[0]
        if n == 0:
            return TrialBatch([], [], (), []) if as_batch else []
        every = self.decimation if record else 0
        runs = [self._run_phase(y, t0, ref, ds, every) for y, t0, ref in self.phase_starts]
        wall = (time.perf_counter() - start) / n
        words = [reason(c, self.reasons) for c in range(FAILED + len(self.reasons))]
        dt = self.dt
        if len(runs) == 1:
            codes, steps, last, nrec, rec = runs[0]
            pick = phase = None
        else:
            pick, phase = self._worst_phase([r[0] for r in runs], [r[1] for r in runs])
            codes, steps, last, nrec = (np.choose(pick, [r[j] for r in runs]) for j in range(4))
            rec = np.stack([runs[k][4][i] for i, k in enumerate(pick)]) if record else runs[0][4]
        if as_batch:            # the common case: arrays, records built only where they are read
            ok = codes == RECOVERED
            columns = {"distance": last, "converged_step": np.where(ok, steps, -1)}
            if phase is not None:
                columns["phase"] = phase
            return TrialBatch(ok, codes, words, steps * dt, wall, columns)
        out = []
        for i, (code, k, distance) in enumerate(zip(codes.tolist(), steps.tolist(), last.tolist(), strict=True)):
            ok = code == RECOVERED
            traj = None
            if record:
                traj = self._trajectory(rec[i, : nrec[i]], self._recorded_steps(k, every, int(nrec[i])),
                                        self.phase_starts[0 if pick is None else pick[i]][1])
            out.append(TrialResult(ok, words[code], k * dt, wall, traj,
                                   {"distance": distance, "converged_step": k if ok else -1}))
        if phase is not None:
            for r, ph in zip(out, phase.tolist(), strict=True):
                r.info["phase"] = ph
        return out

    def probe(self, disturbances: np.ndarray, times) -> list[TrialResult]:
        """Probe trials (:mod:`~robustness_ros.core.dynamics.probes`) of ``disturbances``
        ``(n, d)`` up to ``times[-1]`` s, at every phase of ``attractor.phases``; each reports
        its worst phase: the first that failed, else the one farthest from the cycle at the end."""
        start = time.perf_counter()
        ds = np.atleast_2d(np.asarray(disturbances, dtype=float))
        marks = probe_marks(times, self.dt)
        runs = []
        for y, t0, ref in self.phase_starts:
            y0 = np.repeat(y[None, :], ds.shape[0], axis=0)
            self.apply_disturbance(y0, ds)
            runs.append(self.kernels.probe(np.ascontiguousarray(y0), self.p, float(t0), float(self.dt), ref,
                                           self.tracked_index, self.angular_mask, self.phase_free, marks))
        wall = (time.perf_counter() - start) / max(1, ds.shape[0])
        out = []
        for i in range(ds.shape[0]):
            worst = max(range(len(runs)), key=lambda k: (runs[k][0][i] != RECOVERED, runs[k][2][i, -1]))
            codes, steps, peaks = runs[worst]
            out.append(probe_result(codes[i], steps[i], peaks[i], marks, self.dt, self.reasons, wall,
                                    phase=self.phase_fractions[worst]))
        return out

    def _run_phase(self, start: np.ndarray, t0: float, ref: np.ndarray, ds: np.ndarray, every: int):
        """The compiled trial loop for disturbances ``ds`` applied at one phase's start state."""
        n, s = ds.shape[0], len(self.state_names)
        y0 = np.repeat(start[None, :], n, axis=0)
        self.apply_disturbance(y0, ds)
        rows = min(self.max_steps // every + 2, self.max_record) if every else 0
        rec = np.empty((n if every else 0, rows, s))
        codes, steps, last, nrec = self.kernels.run_trials(
            np.ascontiguousarray(y0), self.p, float(t0), float(self.dt), ref, self.tracked_index,
            self.angular_mask, self.phase_free, self.rule, int(every), rec)
        return codes, steps, last, nrec, rec

    def _worst_phase(self, codes: list[np.ndarray], steps: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Per trial, the phase whose outcome is reported: the first (in ``attractor.phases``
        order) that failed, else the slowest recovery; and that phase as a fraction of the period."""
        codes, steps = np.stack(codes), np.stack(steps)
        failed = codes != RECOVERED
        pick = np.where(failed.any(axis=0), np.argmax(failed, axis=0), np.argmax(steps, axis=0))
        return pick, np.asarray(self.phase_fractions)[pick]

    def derivative(self, t: float, y: np.ndarray) -> np.ndarray:
        """``y'`` of states ``y`` ``(n, s)`` at time ``t`` (the compiled ``rhs``; for checks)."""
        y = np.ascontiguousarray(np.atleast_2d(y), dtype=np.float64)
        return self.kernels.rates(self.p, np.full(y.shape[0], float(t)), y)

    # ------------------------------------------------------------------ trajectories

    @staticmethod
    def _recorded_steps(steps: int, every: int, rows: int) -> np.ndarray:
        """The steps :func:`kernel.run_trials_impl` recorded: 0, every, ... and the deciding one."""
        kept = np.arange(0, steps + 1, every)
        if steps % every:
            kept = np.append(kept, steps)
        return kept[:rows]

    def _trajectory(self, states: np.ndarray, steps: np.ndarray, start_time: float) -> Trajectory:
        t = steps * self.dt
        pos_idx = [self.state_names.index(n) for n in self.position_names]
        if self.velocity_names is not None:
            vel = states[:, [self.state_names.index(n) for n in self.velocity_names]]
        else:
            vel = self.kernels.rates(self.p, start_time + t, np.ascontiguousarray(states))[:, pos_idx]
        return Trajectory(t=t, names=list(self.position_names), position=states[:, pos_idx].copy(), velocity=vel)
