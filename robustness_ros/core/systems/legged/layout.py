"""Which joint and link of a legged robot's URDF plays which part, the same for every engine:
the standing pose slot of each actuated joint, the links allowed to touch the ground (feet)
and the joints a ``joint_torque`` disturbance acts on.

The Laikago's joints are recognised by their URDF names (hip abduction, hip pitch, knee); an
engine reports the joint and link names it loaded and :meth:`LeggedLayout.from_names` checks
the experiment's ``foot_links`` and ``torque_joints`` against them, naming the setting.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...model.options import ExperimentError

POSE_SLOTS = ("abduction_angle", "hip_angle", "knee_angle")


def pose_slot(joint_name: str) -> str:
    """The standing-pose setting of a Laikago leg joint (``abduction_angle``, ``hip_angle``, ``knee_angle``)."""
    if "hip_motor_2_chassis" in joint_name:
        return "abduction_angle"
    if "upper_leg_2_hip_motor" in joint_name:
        return "hip_angle"
    if "lower_leg_2_upper_leg" in joint_name:
        return "knee_angle"
    raise ExperimentError(f"system.settings.urdf: joint {joint_name!r} is not a Laikago leg joint")


def default_foot(link_name: str) -> bool:
    """The Laikago's links that may touch the ground: the toes and the lower legs."""
    return link_name.startswith("toe") or link_name.endswith("lower_leg")


@dataclass(frozen=True)
class LeggedLayout:
    """The parts of a loaded legged robot: ``joint_names`` (actuated, in the engine's order),
    ``link_names`` (every link but the base), each joint's ``pose_slots``, the ``foot_links``
    and the 0/1 ``torque_mask`` over the joints."""

    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    pose_slots: tuple[str, ...]
    foot_links: tuple[str, ...]
    torque_mask: np.ndarray

    @classmethod
    def from_names(cls, joint_names: Sequence[str], link_names: Sequence[str], settings: Mapping) -> LeggedLayout:
        """The layout of a robot with these names; ``settings`` ``foot_links`` and
        ``torque_joints`` (None: the defaults) are checked against them."""
        slots = tuple(pose_slot(n) for n in joint_names)
        feet = settings.get("foot_links")
        if feet is None:
            feet = [n for n in link_names if default_foot(n)]
        unknown = [n for n in feet if n not in link_names]
        if unknown:
            raise ExperimentError(f"system.settings.foot_links: unknown link(s) {unknown}; links: {list(link_names)}")
        torque_joints = settings.get("torque_joints")
        if torque_joints is None:
            torque_joints = [n for n, s in zip(joint_names, slots, strict=True) if s == "knee_angle"]
        unknown = [j for j in torque_joints if j not in joint_names]
        if unknown:
            raise ExperimentError(f"system.settings.torque_joints: unknown joint(s) {unknown}; "
                                  f"joints: {list(joint_names)}")
        mask = np.array([n in torque_joints for n in joint_names], dtype=float)
        return cls(tuple(joint_names), tuple(link_names), slots, tuple(feet), mask)

    def target(self, values: Mapping[str, float]) -> np.ndarray:
        """The standing pose (rad per joint) of the design ``values`` (``abduction_angle``,
        ``hip_angle``, ``knee_angle``)."""
        return np.array([values[s] for s in self.pose_slots], dtype=float)
