"""What a legged-robot experiment may say, the same for every engine: ``system.settings`` and
``failure`` options, the disturbance kinds, failure reasons, coordinates and tunable design
parameters of ``system.type: laikago``.

``engine`` chooses the physics engine (``pybullet``, the default, or ``mujoco``). A few options
belong to one engine and the other ignores them: ``control_mode`` ``position``,
``position_gain``, ``velocity_gain``, ``solver_iterations`` and ``substeps`` are pybullet's,
``mujoco_*`` MuJoCo's (docs/engines.md).
"""

from __future__ import annotations

from ...model.options import Option
from ..disturbances import KINDS

ENGINES = ("pybullet", "mujoco")
CONTROL_MODES = ("torque", "position")

BASE_COORDINATES = ("base_x", "base_y", "base_z", "roll", "pitch", "yaw",
                    "base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz")
DEFAULT_COORDINATES = ("base_z", "roll", "pitch", "base_vx", "base_vy", "base_vz")
LEGGED_KINDS = {k: KINDS[k] for k in ("push_x", "push_y", "push_z", "drop_height", "drop_velocity", "drop_pitch",
                                      "shake_amplitude", "shake_frequency", "joint_torque")}
REASONS = ("base_height", "roll", "pitch", "non_foot_contact")

SETTINGS = {
    "engine": Option("pybullet", str, choices=ENGINES, doc="physics engine (docs/engines.md)"),
    "urdf": Option("laikago/laikago_toes_zup.urdf", str, doc="robot URDF (pybullet_data or urdf/)"),
    "control_mode": Option("torque", str, choices=CONTROL_MODES,
                           doc="PD torques (SI gains) or legacy pybullet motors (pybullet only)"),
    "kp": Option(300.0, float, positive=True, doc="N m/rad, PD stiffness (torque mode)"),
    "kd": Option(8.0, float, nonneg=True, doc="N m s/rad, PD damping (torque mode)"),
    "position_gain": Option(0.3, float, positive=True, doc="pybullet positionGain, dimensionless (position mode)"),
    "velocity_gain": Option(1.0, float, nonneg=True, doc="pybullet velocityGain, dimensionless (position mode)"),
    "max_force": Option(40.0, float, positive=True, doc="N m, motor torque limit"),
    "recovery": Option("upright", str, choices=("upright", "attractor"),
                       doc="upright: upright and at rest in any stance; attractor: within attractor.eps of the settled state"),
    "upright_height_tolerance": Option(0.03, float, positive=True, doc="m, |base_z - settled base_z| to count as upright"),
    "upright_tilt_tolerance": Option(0.1, float, positive=True, doc="rad, |roll|, |pitch| minus the settled ones"),
    "rest_speed": Option(0.03, float, positive=True, doc="m/s, base linear speed to count as at rest"),
    "rest_angular_speed": Option(0.2, float, positive=True, doc="rad/s, base angular speed to count as at rest"),
    "rest_joint_speed": Option(0.2, float, positive=True, doc="rad/s, every joint's speed to count as at rest"),
    "abduction_angle": Option(0.0, float, doc="rad, standing pose of the hip abduction joints"),
    "hip_angle": Option(0.67, float, doc="rad, standing pose of the upper-leg (hip pitch) joints"),
    "knee_angle": Option(-1.25, float, doc="rad, standing pose of the knee joints"),
    "base_mass": Option(13.715, float, positive=True, doc="kg, mass of the trunk (URDF: 13.715)"),
    "mass_scale": Option(1.0, float, positive=True, doc="factor on every link mass (and inertia)"),
    "foot_friction": Option(1.0, float, nonneg=True, doc="lateral friction coefficient of the foot links (toes, lower legs)"),
    "joint_damping": Option(0.0, float, nonneg=True, doc="N m s/rad, viscous damping of every joint"),
    "push_duration": Option(0.1, float, positive=True, doc="s, how long push_* forces act"),
    "shake_duration": Option(2.0, float, positive=True, doc="s, how long the ground shakes"),
    "shake_axis": Option("x", str, choices=("x", "y", "z"), doc="direction of the ground motion"),
    "shake_amplitude": Option(0.0, float, nonneg=True, doc="m, used when D has only shake_frequency"),
    "shake_frequency": Option(0.0, float, nonneg=True, doc="Hz, used when D has only shake_amplitude"),
    "foot_links": Option(None, list, items=str, doc="links allowed to touch the ground (default: toes and lower legs)"),
    "torque_joints": Option(None, list, items=str, doc="joints a joint_torque disturbance acts on (default: the knees)"),
    "torque_duration": Option(0.2, float, positive=True, doc="s, how long joint_torque acts"),
    "solver_iterations": Option(20, int, positive=True,
                                doc="pybullet constraint-solver iterations per step (its own default: 50; docs/bullet.md)"),
    "substeps": Option(1, int, positive=True, doc="pybullet sub-steps per step of system.dt"),
    "mujoco_integrator": Option("euler", str, choices=("euler", "implicit", "implicitfast", "rk4"),
                                doc="MuJoCo integrator (euler: the servo's PD explicit, as pybullet's; docs/engines.md)"),
    "mujoco_cone": Option("pyramidal", str, choices=("pyramidal", "elliptic"), doc="MuJoCo friction cone"),
    "mujoco_noslip_iterations": Option(0, int, nonneg=True,
                                       doc="MuJoCo's no-slip solver iterations (0: off; soft contacts creep)"),
    "mujoco_threads": Option(1, int, positive=True, doc="threads a batch of MuJoCo trials runs on"),
}

FAILURE = {
    "min_base_height": Option(0.2, float, positive=True, doc="m, base below this is a fall"),
    "max_roll": Option(0.8, float, positive=True, doc="rad"),
    "max_pitch": Option(0.8, float, positive=True, doc="rad"),
    "non_foot_contact": Option(True, bool, doc="any link but the toes touching the ground fails"),
    "state_limit": Option(1e3, float, positive=True, doc="|coordinate| beyond this (or NaN) is 'nan'"),
}

TUNABLE = ("kp", "kd", "position_gain", "velocity_gain", "max_force", "abduction_angle", "hip_angle", "knee_angle",
           "base_mass", "mass_scale", "foot_friction", "joint_damping")


class LeggedSpec:
    """The class attributes a legged-robot system of any engine declares (mixed into each)."""

    type_name = "laikago"
    kinds = LEGGED_KINDS
    reasons = REASONS
    default_coordinates = DEFAULT_COORDINATES
    tunable = TUNABLE
    settings_spec = SETTINGS
    failure_spec = FAILURE
