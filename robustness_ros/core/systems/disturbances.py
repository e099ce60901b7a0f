"""Disturbance kinds of the physics-engine systems (pybullet, MuJoCo) and how a disturbance
vector becomes one trial's forcing.

Each dimension of an experiment's D has a ``kind`` (see :data:`KINDS`); an experiment
combines any of the kinds its system supports, and dimensions of the same kind add up.
Initial-state kinds change the settled state at t = 0; forcing kinds act for a duration
from ``system.settings`` (an engine's applied forces last one step, so they are re-applied
every step).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..model.experiment import ExperimentError
from ..model.spaces import DisturbanceSpace

KINDS: dict[str, str] = {
    "push_x": "N, force on the base centre of mass along world x for push_duration s",
    "push_y": "N, force on the base along world y for push_duration s",
    "push_z": "N, force on the base along world z for push_duration s",
    "drop_height": "m, extra initial height of the settled robot above its standing height",
    "drop_velocity": "m/s, initial downward base velocity (negative: upward)",
    "drop_pitch": "rad, initial trunk pitch about world y (positive: nose down), lowest point kept, then dropped",
    "shake_amplitude": "m, amplitude of a sinusoidal ground motion along shake_axis for shake_duration s",
    "shake_frequency": "Hz, frequency of that ground motion",
    "joint_torque": "N m, extra torque on the torque_joints for torque_duration s",
    "initial_angle": "rad, initial joint angle offset (pendulum)",
    "initial_velocity": "rad/s, initial joint velocity (pendulum)",
    "impulse": "N m s, angular impulse at the joint: velocity += J / (m l^2) (pendulum)",
}


def check_kinds(space: DisturbanceSpace, supported: Iterable[str], type_name: str) -> None:
    """Reject dimensions whose kind the system cannot apply, naming ``disturbances[i].kind``."""
    supported = list(supported)
    for i, dim in enumerate(space.dimensions):
        if dim.kind not in supported:
            raise ExperimentError(f"disturbances[{i}].kind: {dim.kind!r} is not supported by system type "
                                  f"{type_name!r}; supported: {supported}")


@dataclass
class Disturbance:
    """One trial's disturbance, by effect, in physical units."""

    push: np.ndarray                 # (3,) N on the base
    push_steps: int = 0
    drop_height: float = 0.0
    drop_velocity: float = 0.0
    drop_pitch: float = 0.0
    shake_amplitude: float = 0.0
    shake_frequency: float = 0.0
    shake_steps: int = 0
    shake_axis: int = 0
    joint_torque: float = 0.0
    torque_steps: int = 0
    initial_angle: float = 0.0
    initial_velocity: float = 0.0
    impulse: float = 0.0

    @classmethod
    def from_vector(cls, space: DisturbanceSpace, values, settings: Mapping, dt: float) -> Disturbance:
        """Sum the components of ``values`` by kind; durations come from ``settings``
        (``push_duration``, ``shake_duration``, ``torque_duration``, in s)."""
        by_kind: dict[str, float] = {}
        for dim, v in zip(space.dimensions, np.asarray(values, dtype=float), strict=True):
            by_kind[dim.kind] = by_kind.get(dim.kind, 0.0) + float(v)

        def steps(key: str) -> int:
            return max(1, round(settings.get(key, 0.0) / dt))

        d = cls(push=np.array([by_kind.get("push_x", 0.0), by_kind.get("push_y", 0.0), by_kind.get("push_z", 0.0)]))
        if np.any(d.push):
            d.push_steps = steps("push_duration")
        d.drop_height = by_kind.get("drop_height", 0.0)
        d.drop_velocity = by_kind.get("drop_velocity", 0.0)
        d.drop_pitch = by_kind.get("drop_pitch", 0.0)
        if "shake_amplitude" in by_kind or "shake_frequency" in by_kind:
            d.shake_amplitude = by_kind.get("shake_amplitude", settings.get("shake_amplitude", 0.0))
            d.shake_frequency = by_kind.get("shake_frequency", settings.get("shake_frequency", 0.0))
            if d.shake_amplitude and d.shake_frequency:
                d.shake_steps = steps("shake_duration")
                d.shake_axis = "xyz".index(settings.get("shake_axis", "x"))
        d.joint_torque = by_kind.get("joint_torque", 0.0)
        if d.joint_torque:
            d.torque_steps = steps("torque_duration")
        d.initial_angle = by_kind.get("initial_angle", 0.0)
        d.initial_velocity = by_kind.get("initial_velocity", 0.0)
        d.impulse = by_kind.get("impulse", 0.0)
        return d

    @property
    def forcing_steps(self) -> int:
        """Steps until the last forcing has ended (recovery is only checked after)."""
        return max(self.push_steps, self.shake_steps, self.torque_steps)

    def ground_acceleration(self, step: int, dt: float) -> float:
        """Ground acceleration along the shake axis at ``step`` for a ground motion
        ``x(t) = A sin(2 pi f t)``: ``-A (2 pi f)^2 sin(2 pi f t)``."""
        w = 2.0 * math.pi * self.shake_frequency
        return -self.shake_amplitude * w * w * math.sin(w * step * dt)
