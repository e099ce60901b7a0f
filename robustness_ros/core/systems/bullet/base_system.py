"""The trial machinery shared by the pybullet systems: settle onto the attractor once,
save that world, and run every trial from a restore of it until its outcome is decided.

A subclass says what its world is, how to step it, read it (tracked coordinates, failure
predicates) and disturb it (the hooks at the end); this class implements the System protocol
on top: ``set_parameters`` re-settles when a parameter changed, ``run_trial`` restores,
applies the disturbance and runs the shared trial loop
(:func:`robustness_ros.core.dynamics.loop.run_until_decided`): the recovery rule every system
uses, with the window counted from the first state after the forcing ended. Settling is the
shared fixed-point detection and polish (:func:`~robustness_ros.core.dynamics.loop.
settle_fixed_point`) on the generalized velocities.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import numpy as np

from ...dynamics.attractors import Attractor, check_expected
from ...dynamics.loop import run_until_decided, settle_fixed_point
from ...dynamics.recovery import RECOVERED, RecoveryRule, reason
from ...model.experiment import Experiment, ExperimentError
from ...model.frames import to_parent_frames
from ...model.options import Option, read_options
from ...model.system import Trajectory, TrialResult
from .description import robot_description
from .disturbances import Disturbance, check_kinds
from .world import BulletWorld, resolve_urdf


class SettleError(RuntimeError):
    """The undisturbed system did not reach a fixed point within ``attractor.settle_time``."""


class BulletSystem:
    """Base class of the pybullet systems (implements :class:`~robustness_ros.core.system.System`)."""

    type_name = ""
    kinds: dict[str, str] = {}         # disturbance kind -> what it does (from disturbances.KINDS)
    reasons: tuple[str, ...] = ()      # predicates() == j -> reasons[j - 1]
    default_coordinates: tuple[str, ...] = ()
    tunable: tuple[str, ...] = ()      # parameter names P may expose (each is also a setting)
    gravity = 9.81                     # m/s^2, down -z

    settings_spec: dict[str, Option] = {}   # system.settings
    failure_spec: dict[str, Option] = {}    # failure

    @classmethod
    def check(cls, experiment: Experiment) -> tuple[dict, dict]:
        """Validate options, kinds, parameters and attractor type without building a world;
        returns the read ``(settings, failure)`` options."""
        settings = read_options(experiment.system.settings, cls.settings_spec, "system.settings")
        failure = read_options(experiment.failure, cls.failure_spec, "failure")
        check_kinds(experiment.space, cls.kinds, cls.type_name)
        for i, p in enumerate(experiment.parameters.parameters):
            if p.name not in cls.tunable:
                raise ExperimentError(f"parameters[{i}].name: {p.name!r} is not a parameter of system type "
                                      f"{cls.type_name!r}; tunable: {list(cls.tunable)}")
        att = experiment.attractor
        if att.type != "fixed_point":
            raise ExperimentError(f"attractor.type: system type {cls.type_name!r} settles onto a fixed point, "
                                  f"got {att.type!r}")
        return settings, failure

    @classmethod
    def from_experiment(cls, experiment: Experiment) -> BulletSystem:
        return cls(experiment)

    def __init__(self, experiment: Experiment):
        settings, failure = self.check(experiment)
        self.experiment = experiment
        self.space = experiment.space
        self.dt = experiment.system.dt
        self.t_max = experiment.system.t_max
        self.settings = settings
        self.failure = failure
        att = experiment.attractor
        self.coordinates = list(att.coordinates or self.default_coordinates)
        self.eps = att.eps
        self.window_steps = max(1, round(att.window / self.dt))
        self.max_steps = max(1, round(self.t_max / self.dt))
        self.rule = RecoveryRule(self.eps, self.window_steps, self.max_steps)
        self.decimation = experiment.log.decimation
        self.max_record = experiment.log.max_steps
        self.parameters: dict[str, float] = {}
        self.attractor: Attractor | None = None
        self.warnings: list[str] = []      # attractor checks that failed (as the ODE systems report them)
        self._state_id: int | None = None
        self.world = BulletWorld(self.dt, gravity=self.gravity)
        try:
            self.build_world()
            unknown = [c for c in self.coordinates if c not in self.coordinate_names()]
            if unknown:
                raise ExperimentError(f"attractor.coordinates: unknown coordinate(s) {unknown}; "
                                      f"known: {self.coordinate_names()}")
            self.bind_coordinates()
        except Exception:
            self.world.close()
            raise
        self.set_parameters(experiment.parameters.defaults())

    # ---- System protocol ------------------------------------------------------------

    def set_parameters(self, values: Mapping[str, float]) -> None:
        """Apply design parameters (every name must be tunable) and re-settle if any changed."""
        values = {k: float(v) for k, v in values.items()}
        for name in values:
            if name not in self.tunable:
                raise ValueError(f"unknown parameter {name!r} for {self.type_name}; tunable: {list(self.tunable)}")
        if self._state_id is not None and values == self.parameters:
            return
        self.parameters = values  # settle() names them; it forgets the old settled state first
        try:
            self.apply_parameters({**{k: self.settings[k] for k in self.tunable}, **values})
            self.settle()
        except Exception:
            self.parameters = {}  # a design that cannot settle must not look applied: the next call applies again
            raise

    def run_trial(self, disturbance, record: bool = False) -> TrialResult:
        wall0 = time.perf_counter()
        vector = self.space.vector(disturbance)
        self.world.restore(self._state_id)
        plan = Disturbance.from_vector(self.space, vector, self.settings, self.dt)
        self.apply_disturbance(plan)
        rows: list = []

        def keep(step: int) -> None:
            if len(rows) < self.max_record:
                self._record(rows, step * self.dt)

        trial = _Trial(self, plan)
        target, rule = self.recovery()
        decision = run_until_decided(trial, rule, target, converge_from=plan.forcing_steps,
                                     record=keep if record else None, record_every=self.decimation)
        recovered = decision.code == RECOVERED
        distance = decision.distance
        if not np.isfinite(distance):   # decided before the distance counted (a fall during the forcing)
            distance = float(target.distance(0, trial.last_finite)) if trial.last_finite is not None else distance
        return TrialResult(recovered=recovered, reason=reason(decision.code, self.reasons),
                           sim_duration=decision.steps * self.dt, wall_duration=time.perf_counter() - wall0,
                           trajectory=self.trajectory(rows) if record else None,
                           info={"distance": distance, "converged_step": decision.steps if recovered else -1})

    def recovery(self) -> tuple[Attractor, RecoveryRule]:
        """What a trial must return to, and the rule: the settled attractor within
        ``attractor.eps`` (a subclass may compare :meth:`trial_state` with another target)."""
        return self.attractor, self.rule

    def trial_state(self) -> np.ndarray:
        """What the trial loop compares with :meth:`recovery`'s target (also reads what
        :meth:`finite` and :meth:`predicates` need)."""
        return self.tracked_state()

    # ---- settling -------------------------------------------------------------------

    def settle(self) -> Attractor:
        """Run the undisturbed system from its initial pose until the generalized velocities
        show a fixed point (then polished), and save that world as the start of every trial.
        ``warnings`` says (for this design only) if it is not the expected attractor."""
        self.warnings = []
        if self._state_id is not None:
            self.world.discard(self._state_id)
            self._state_id = None
        self.reset_initial()
        att = self.experiment.attractor
        steps = max(1, round(att.settle_time / self.dt))

        def advance(step: int) -> None:
            self.before_step(None, 0)
            self.world.step()

        found = settle_fixed_point(self.velocities, advance, self.dt, self.eps, self.window_steps, steps)
        if found is None:
            raise SettleError(f"{self.type_name}: no fixed point within attractor.settle_time = "
                              f"{att.settle_time} s (eps {self.eps}, window {att.window} s) with parameters "
                              f"{self.parameters}; state {dict(zip(self.coordinates, self.tracked_state(), strict=True))}")
        self._state_id = self.world.save()
        self.attractor = Attractor("fixed_point", self.coordinates, self.tracked_state()[None, :],
                                   found_at=found * self.dt, info={"parameters": dict(self.parameters)})
        warning = check_expected(self.attractor, att.expected, att.expected_tolerance)
        if warning:
            self.warnings.append(f"{self.experiment.name}: {warning} (parameters {self.parameters})")
        return self.attractor

    # ---- helpers for subclasses -----------------------------------------------------

    @staticmethod
    def non_finite(x, limit: float) -> bool:
        """True when any value is NaN/inf or beyond ``limit`` in magnitude (one sum: NaN and
        inf fail the comparison)."""
        return not sum(map(abs, x)) < limit

    def _record(self, rows: list, t: float) -> None:
        """One recorded step: :meth:`record_row` plus the world poses of the link frames."""
        rows.append((*self.record_row(t), self.robot.frames.world_poses()))

    def trajectory(self, rows: list) -> Trajectory:
        t, pos, vel, pose, effort, links = (np.array(col) for col in zip(*rows, strict=True))
        frames = self.robot.frames
        return Trajectory(t=t, names=self.joint_names(), position=pos, velocity=vel,
                          base_pose=pose if pose.ndim == 2 and pose.shape[1] == 7 else None, effort=effort,
                          links=list(frames.links), link_parents=list(frames.parent_names),
                          link_transforms=to_parent_frames(links, frames.parents))

    @classmethod
    def describe(cls, experiment: Experiment, parameters: Mapping[str, float]) -> str:
        """The ``robot_description`` (URDF text) of this system for ``parameters``, without a
        world (the log of a run is opened where no system is built)."""
        settings = read_options(experiment.system.settings, cls.settings_spec, "system.settings")
        return robot_description(resolve_urdf(settings["urdf"]))

    def robot_description(self) -> str:
        """The ``robot_description`` of the robot as it is now (the simulator node publishes it)."""
        return self.describe(self.experiment, self.parameters)

    def close(self) -> None:
        self.world.close()

    # ---- hooks ----------------------------------------------------------------------

    def coordinate_names(self) -> list[str]:
        """Every coordinate name :meth:`tracked` can report (for validation)."""
        raise NotImplementedError

    def joint_names(self) -> list[str]:
        raise NotImplementedError

    def build_world(self) -> None:
        """Load bodies once (called from the constructor)."""
        raise NotImplementedError

    def bind_coordinates(self) -> None:
        """Prepare :meth:`tracked` for the validated :attr:`coordinates`."""

    def apply_parameters(self, values: dict[str, float]) -> None:
        """Push parameter values (all tunables) into the world and the controller."""
        raise NotImplementedError

    def reset_initial(self) -> None:
        """Put the world into its undisturbed initial state before settling."""
        raise NotImplementedError

    def tracked_state(self) -> np.ndarray:
        """The tracked coordinates now, in :attr:`coordinates` order (float64)."""
        raise NotImplementedError

    def velocities(self) -> np.ndarray:
        """Generalized velocities now (for fixed-point detection)."""
        raise NotImplementedError

    def finite(self) -> bool:
        """The state read by the last :meth:`tracked_state` is finite (and not blown up)."""
        raise NotImplementedError

    def predicates(self) -> int:
        """0, or ``j`` when the ``j``-th of :attr:`reasons` fires now (after :meth:`tracked_state`)."""
        raise NotImplementedError

    def apply_disturbance(self, plan: Disturbance) -> None:
        """Apply the initial-state part of a disturbance right after the restore."""

    def before_step(self, plan: Disturbance | None, step: int) -> None:
        """Per-step control and forcing before step ``step`` (0-based) of a trial; ``plan``
        is None while settling. Forcing that persists in the world (gravity, extra torques)
        must be undone at ``step == plan.forcing_steps``."""

    def record_row(self, t: float) -> tuple:
        """(t, joint positions, joint velocities, base pose or [], joint efforts) now."""
        raise NotImplementedError


class _Trial:
    """One trial of a :class:`BulletSystem` as the shared loop steps it (:class:`~robustness_ros.
    core.dynamics.loop.Stepped`)."""

    def __init__(self, system: BulletSystem, plan: Disturbance):
        self.system = system
        self.plan = plan
        self.last_finite: np.ndarray | None = None   # the last finite observation (a distance for every trial)

    def observe(self) -> tuple[np.ndarray, bool, int]:
        s = self.system
        x = s.trial_state()
        finite = s.finite()
        if finite:
            self.last_finite = x
        return x, finite, s.predicates() if finite else 0

    def advance(self, step: int) -> None:
        self.system.before_step(self.plan, step)
        self.system.world.step()
