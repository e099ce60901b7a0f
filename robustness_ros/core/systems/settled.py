"""What every physics-engine system (pybullet, MuJoCo) shares around its engine: the checks an
experiment gets before any world is built, design parameters that re-settle the system when
they change, the settled fixed point as the attractor (checked against the expected one),
the recorded trajectory with its link frames, and the robot's URDF for viewers.

A subclass builds its world, applies the design (:meth:`SettledSystem.apply_parameters`),
settles it (:meth:`SettledSystem.settle`, ending in :meth:`SettledSystem.settled`) and runs
trials; the System protocol's ``set_parameters`` is here.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..dynamics.attractors import Attractor, check_expected
from ..dynamics.recovery import RecoveryRule
from ..model.experiment import Experiment, ExperimentError
from ..model.frames import WORLD, to_parent_frames
from ..model.options import Option, read_options
from ..model.system import Trajectory
from .disturbances import check_kinds
from .urdf import resolve_urdf, robot_description


class SettleError(ExperimentError, RuntimeError):
    """The undisturbed system did not reach a fixed point within ``attractor.settle_time`` (or
    did, fallen): a design or setting that cannot stand, so an error naming the fields to change
    (the command line prints it as one line, the optimiser scores the design as failing)."""


class SettledSystem:
    """Base of the physics-engine systems (implements the parameter side of
    :class:`~robustness_ros.core.model.system.System`)."""

    type_name = ""
    kinds: dict[str, str] = {}         # disturbance kind -> what it does (from disturbances.KINDS)
    reasons: tuple[str, ...] = ()      # predicates() == j -> reasons[j - 1]
    default_coordinates: tuple[str, ...] = ()
    tunable: tuple[str, ...] = ()      # parameter names P may expose (each is also a setting)
    gravity = 9.81                     # m/s^2, down -z

    settings_spec: dict[str, Option] = {}   # system.settings
    failure_spec: dict[str, Option] = {}    # failure

    @classmethod
    def settings_doc(cls, experiment: Experiment) -> Mapping:
        """The ``system.settings`` the experiment gives (a subclass may add defaults of its own)."""
        return experiment.system.settings or {}

    @classmethod
    def check(cls, experiment: Experiment) -> tuple[dict, dict]:
        """Validate options, kinds, parameters and attractor type without building a world;
        returns the read ``(settings, failure)`` options."""
        settings = read_options(cls.settings_doc(experiment), cls.settings_spec, "system.settings")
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
    def from_experiment(cls, experiment: Experiment) -> SettledSystem:
        return cls(experiment)

    def __init__(self, experiment: Experiment):
        """Read the experiment; the subclass then builds its world and calls
        ``set_parameters(experiment.parameters.defaults())``."""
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
        self.settle_steps = max(1, round(att.settle_time / self.dt))
        self.rule = RecoveryRule(self.eps, self.window_steps, self.max_steps)
        self.decimation = experiment.log.decimation
        self.max_record = experiment.log.max_steps
        self.parameters: dict[str, float] = {}
        self.attractor: Attractor | None = None
        self.warnings: list[str] = []      # attractor checks that failed (as the ODE systems report them)

    def check_coordinates(self) -> None:
        """Refuse tracked coordinates the built system cannot report, naming ``attractor.coordinates``."""
        unknown = [c for c in self.coordinates if c not in self.coordinate_names()]
        if unknown:
            raise ExperimentError(f"attractor.coordinates: unknown coordinate(s) {unknown}; "
                                  f"known: {self.coordinate_names()}")

    # ---- System protocol ------------------------------------------------------------

    @property
    def is_settled(self) -> bool:
        """A settled state to start trials from exists (for the parameters applied)."""
        raise NotImplementedError

    def set_parameters(self, values: Mapping[str, float]) -> None:
        """Apply design parameters (every name must be tunable) and re-settle if any changed."""
        values = {k: float(v) for k, v in values.items()}
        for name in values:
            if name not in self.tunable:
                raise ValueError(f"unknown parameter {name!r} for {self.type_name}; tunable: {list(self.tunable)}")
        if self.is_settled and values == self.parameters:
            return
        self.parameters = values  # settle() names them; it forgets the old settled state first
        self.warnings = []
        try:
            self.apply_parameters({**{k: self.settings[k] for k in self.tunable}, **values})
            self.settle()
            self.warnings += self.experiment.design_warnings
        except Exception:
            self.parameters = {}  # a design that cannot settle must not look applied: the next call applies again
            raise

    def recovery(self) -> tuple[Attractor, RecoveryRule]:
        """What a trial must return to, and the rule: the settled attractor within
        ``attractor.eps`` (a subclass may compare another trial state with another target)."""
        return self.attractor, self.rule

    # ---- settling -------------------------------------------------------------------

    def settle_failed(self, state) -> SettleError:
        """The error of a design that found no fixed point, with the tracked ``state`` it ended in."""
        att = self.experiment.attractor
        where = {c: round(float(v), 4) for c, v in zip(self.coordinates, state, strict=True)}
        return SettleError(f"{self.type_name}: no fixed point within attractor.settle_time = "
                           f"{att.settle_time} s (eps {self.eps}, window {att.window} s) with parameters "
                           f"{self.parameters}; state {where}")

    def settled(self, found_step: int, state: np.ndarray) -> Attractor:
        """The attractor of a settled system: the fixed point ``state`` (tracked coordinates),
        detected at ``found_step``; ``warnings`` says (for this design only) if it is not the
        expected one."""
        att = self.experiment.attractor
        self.attractor = Attractor("fixed_point", self.coordinates, np.asarray(state, dtype=float)[None, :],
                                   found_at=found_step * self.dt, info={"parameters": dict(self.parameters)})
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

    def make_trajectory(self, t, position, velocity, base_pose, effort, link_world, links: list[str],
                        parents: list[int]) -> Trajectory:
        """A recorded trajectory; ``link_world`` ``(T, L, 7)`` world poses of the URDF link
        frames ``links`` (``parents``: indices into them, -1 for the world) become the TF tree."""
        pose = np.asarray(base_pose, dtype=float)
        return Trajectory(t=np.asarray(t, dtype=float), names=self.joint_names(), position=np.asarray(position),
                          velocity=np.asarray(velocity), effort=np.asarray(effort),
                          base_pose=pose if pose.ndim == 2 and pose.shape[1] == 7 else None,
                          links=list(links), link_parents=[WORLD if p < 0 else links[p] for p in parents],
                          link_transforms=to_parent_frames(np.asarray(link_world, dtype=float), parents))

    @classmethod
    def describe(cls, experiment: Experiment, parameters: Mapping[str, float]) -> str:
        """The ``robot_description`` (URDF text) of this system for ``parameters``, without a
        world (the log of a run is opened where no system is built)."""
        settings = read_options(cls.settings_doc(experiment), cls.settings_spec, "system.settings")
        return robot_description(resolve_urdf(settings["urdf"]))

    def robot_description(self) -> str:
        """The ``robot_description`` of the robot as it is now (the simulator node publishes it)."""
        return self.describe(self.experiment, self.parameters)

    # ---- hooks ----------------------------------------------------------------------

    def coordinate_names(self) -> list[str]:
        """Every coordinate name the system can track (for validation)."""
        raise NotImplementedError

    def joint_names(self) -> list[str]:
        raise NotImplementedError

    def apply_parameters(self, values: dict[str, float]) -> None:
        """Push parameter values (all tunables) into the world and the controller."""
        raise NotImplementedError

    def settle(self) -> Attractor:
        """Settle the undisturbed system onto its fixed point and keep it as every trial's start."""
        raise NotImplementedError
