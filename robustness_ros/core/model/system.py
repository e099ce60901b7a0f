"""The narrow interface between the generic algorithms and a simulated system.

A system's author writes two things (the seed's promise): *apply these parameters* and
*run one disturbed trial and say whether it recovered*. Sampling, bisection, parallelism,
logging and optimisation are generic and only talk to a system through this module.

Every trial starts from the system's settled attractor, applies one disturbance given in
physical units of the experiment's disturbance space, and simulates until the outcome is
decided (recovered, failed by a task predicate, or the horizon ``t_max`` ran out).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from .spaces import DisturbanceSpace


@dataclass
class Trajectory:
    """Recorded states of one trial, for logs and plots.

    ``t`` has shape ``(T,)`` in simulated seconds since the disturbance started;
    ``position``/``velocity`` have shape ``(T, n)`` for the generalized coordinates
    ``names``; ``base_pose`` is ``(T, 7)`` (x, y, z, qx, qy, qz, qw) for floating-base
    robots; ``effort`` is ``(T, n)`` joint torques where the system knows them.

    Robots with a URDF also give the pose of every link frame, as a TF tree (what
    robot_state_publisher would compute, so a log shows the robot without it): ``links``
    are the URDF link names (the base link first), ``link_parents`` each one's parent frame
    (``"world"`` for the base link) and ``link_transforms`` ``(T, L, 7)`` each link's pose
    in its parent frame, ``(x, y, z, qx, qy, qz, qw)``.
    """

    t: np.ndarray
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray
    base_pose: np.ndarray | None = None
    effort: np.ndarray | None = None
    links: list[str] | None = None
    link_parents: list[str] | None = None
    link_transforms: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)


@dataclass
class TrialResult:
    """Outcome of one disturbed trial.

    ``reason`` is empty when the trial recovered and a short machine-readable word
    otherwise (``"diverged"``, ``"timeout"``, ``"base_height"``, ``"nan"``,
    ``"exception: ..."``, ``"worker_died"``); ``sim_duration`` is the simulated time until
    the outcome was decided.
    """

    recovered: bool
    reason: str = ""
    sim_duration: float = 0.0
    wall_duration: float = 0.0
    trajectory: Trajectory | None = None
    info: dict = field(default_factory=dict)

    @classmethod
    def failure(cls, reason: str, **kwargs) -> TrialResult:
        return cls(recovered=False, reason=reason, **kwargs)


@runtime_checkable
class System(Protocol):
    """What the algorithms need from a system.

    ``space`` is the experiment's disturbance space. ``set_parameters`` applies design
    parameters (physical units, every parameter of the experiment's P) and re-settles the
    system onto its attractor if needed. ``run_trial`` applies ``disturbance`` (physical
    units, shape ``(d,)``) to the settled system and simulates to an outcome; with
    ``record`` it returns the trajectory too.

    A system that simulates a robot from a URDF may also have the class method
    ``describe(experiment, parameters) -> str``, its ``robot_description`` (URDF text), which
    logs and the simulator node publish for viewers. Its class is a :class:`SystemType`.
    """

    space: DisturbanceSpace

    def set_parameters(self, values: Mapping[str, float]) -> None: ...

    def run_trial(self, disturbance: np.ndarray, record: bool = False) -> TrialResult: ...


@runtime_checkable
class BatchSystem(System, Protocol):
    """A system that can simulate many disturbances at once (vectorised ODE systems).

    ``run_batch`` takes physical disturbances of shape ``(n, d)`` and returns ``n``
    results in the same order.
    """

    def run_batch(self, disturbances: np.ndarray, record: bool = False) -> list[TrialResult]: ...


@runtime_checkable
class SystemType(Protocol):
    """What a system's class offers the experiment it is named by (``system.type``; the
    registry of names is core/systems/registry.py): ``check`` validates what the system reads
    from the experiment without simulating (raising an ``ExperimentError`` naming the field),
    ``from_experiment`` builds it (it settles onto its attractor)."""

    @classmethod
    def check(cls, experiment) -> None: ...

    @classmethod
    def from_experiment(cls, experiment) -> System: ...
