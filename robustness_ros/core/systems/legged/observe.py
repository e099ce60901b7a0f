"""What a legged robot's trial loop reads at every step, compiled once for every engine: the
trunk's attitude, whether the robot is upright and at rest, and whether it has fallen.

An engine reports the *base* ``(12,)``: trunk position (m), roll, pitch, yaw (rad, pybullet's
and ROS's ``R = Rz(yaw) Ry(pitch) Rx(roll)``), linear and angular velocity (world frame), plus
the largest joint speed and whether anything but a foot touches the ground. pybullet calls
these functions from its Python loop; the MuJoCo engine inlines them in its compiled decision
over a whole batch (:mod:`robustness_ros.core.systems.mujoco.kernel`).

- :func:`upright_distance`: the largest of ``|z - z*|``, ``|roll - roll*|``, ``|pitch - pitch*|``,
  base speed, base angular speed and joint speed, each over its tolerance (settled values
  ``*``); below 1 is upright and at rest (``recovery: upright``).
- :func:`fall_code`: 0, or which of the failure reasons fires first (base height, roll, pitch,
  non-foot contact).
- :func:`within_limit`: finite and not blown up (``failure.state_limit``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numba import njit

from ...dynamics.distance import wrap


@njit(cache=True, inline="always")
def euler_from_quaternion(x, y, z, w):
    """Roll, pitch, yaw of a unit quaternion ``(x, y, z, w)`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
    s = 2.0 * (w * y - z * x)
    s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, np.arcsin(s), yaw


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """The unit quaternion ``(x, y, z, w)`` of roll, pitch, yaw (the inverse of :func:`euler_from_quaternion`)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


@njit(cache=True, inline="always")
def upright_distance(base, joint_speed, ref, scale):
    """How far from upright and at rest (< 1 inside): ``ref`` = settled ``(z, roll, pitch)``,
    ``scale`` = the inverse tolerances ``(height, tilt, speed, angular speed, joint speed)``."""
    d = abs(base[2] - ref[0]) * scale[0]
    d = max(d, abs(wrap(base[3] - ref[1])) * scale[1])
    d = max(d, abs(wrap(base[4] - ref[2])) * scale[1])
    d = max(d, np.sqrt(base[6] * base[6] + base[7] * base[7] + base[8] * base[8]) * scale[2])
    d = max(d, np.sqrt(base[9] * base[9] + base[10] * base[10] + base[11] * base[11]) * scale[3])
    return max(d, joint_speed * scale[4])


@njit(cache=True, inline="always")
def fall_code(base, non_foot_contact, limits):
    """0, or 1 base too low, 2 rolled, 3 pitched, 4 a non-foot contact (in that order);
    ``limits`` = ``(min_base_height, max_roll, max_pitch)``."""
    if base[2] < limits[0]:
        return 1
    if abs(base[3]) > limits[1]:
        return 2
    if abs(base[4]) > limits[2]:
        return 3
    if non_foot_contact:
        return 4
    return 0


@njit(cache=True, inline="always")
def within_limit(values, limit):
    """Every value finite and the sum of magnitudes below ``limit`` (NaN and inf fail the comparison)."""
    acc = 0.0
    for v in values:
        acc += abs(v)
    return acc < limit


def upright_scale(settings: Mapping) -> np.ndarray:
    """The inverse tolerances :func:`upright_distance` takes, from ``system.settings``."""
    return 1.0 / np.array([settings["upright_height_tolerance"], settings["upright_tilt_tolerance"],
                           settings["rest_speed"], settings["rest_angular_speed"], settings["rest_joint_speed"]])


def fall_limits(failure: Mapping) -> np.ndarray:
    """The limits :func:`fall_code` takes, from the ``failure`` section."""
    return np.array([failure["min_base_height"], failure["max_roll"], failure["max_pitch"]], dtype=float)
