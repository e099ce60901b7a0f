"""What a legged-robot experiment may say, the same for every engine: ``system.settings`` and
``failure`` options, the disturbance kinds, failure reasons, coordinates and tunable design
parameters of ``system.type: legged`` (any robot, from its URDF), the checks every engine makes
(a stance given two ways, a robot that falls while settling) and the Laikago's preset
(``system.type: laikago``: ``legged`` with the Laikago's URDF and raked pose as defaults).

``engine`` chooses the physics engine (``pybullet``, the default, or ``mujoco``). A few options
belong to one engine and the other ignores them: ``control_mode`` ``position``,
``position_gain``, ``velocity_gain``, ``solver_iterations`` and ``substeps`` are pybullet's,
``mujoco_*`` MuJoCo's (docs/engines.md).
"""

from __future__ import annotations

from collections.abc import Mapping

from ...model.experiment import Experiment
from ...model.options import ExperimentError, Option
from ..disturbances import KINDS
from ..settled import SettleError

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
    "urdf": Option(None, str, doc="robot URDF: a file, package://pkg/path (ament index), this package's urdf/ "
                                  "or pybullet_data"),
    "trunk_link": Option(None, str, doc="the trunk (pushed, its attitude read): the URDF's root link"),
    "joints": Option(None, dict, doc="role (abduction, hip, knee) -> joint names or a regular expression "
                                     "(default: by depth along each leg)"),
    "pose": Option(None, dict, doc="joint name or regular expression -> fixed standing angle (rad)"),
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
    "abduction_angle": Option(0.0, float, doc="rad, standing pose of the abduction joints (positive: feet outward)"),
    "hip_angle": Option(0.0, float, doc="rad, standing pose of the hip joints (with a stance: the solver's start)"),
    "knee_angle": Option(0.0, float, doc="rad, standing pose of the knee joints (with a stance: the solver's start)"),
    "stance_height": Option(None, float, positive=True,
                            doc="m, each foot this far below its hip joint (hip and knee solved; None: the angles)"),
    "toe_offset": Option(0.0, float, doc="m, each foot this far ahead of its hip joint (with stance_height)"),
    "base_mass": Option(None, float, positive=True, doc="kg, mass of the trunk (None: the URDF's)"),
    "mass_scale": Option(1.0, float, positive=True, doc="factor on every link mass (and inertia)"),
    "foot_friction": Option(1.0, float, nonneg=True, doc="lateral friction coefficient of the foot links (toes, lower legs)"),
    "joint_damping": Option(0.0, float, nonneg=True, doc="N m s/rad, viscous damping of every joint"),
    "push_duration": Option(0.1, float, positive=True, doc="s, how long push_* forces act"),
    "shake_duration": Option(2.0, float, positive=True, doc="s, how long the ground shakes"),
    "shake_ramp_periods": Option(0.0, float, nonneg=True,
                                 doc="periods at the end of the shaking over which it fades out (0: cut off)"),
    "shake_axis": Option("x", str, choices=("x", "y", "z"), doc="direction of the ground motion"),
    "shake_amplitude": Option(0.0, float, nonneg=True, doc="m, used when D has only shake_frequency"),
    "shake_frequency": Option(0.0, float, nonneg=True, doc="Hz, used when D has only shake_amplitude"),
    "foot_links": Option(None, list, items=str, doc="links allowed to touch the ground (default: every link below a knee)"),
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
           "stance_height", "toe_offset", "base_mass", "mass_scale", "foot_friction", "joint_damping")

# system.type laikago: the Laikago's URDF and the raked pose of its first experiments (toes 7.4 cm
# behind the hips); the shipped Laikago experiments are system.type legged with a stance instead
LAIKAGO = {"urdf": "laikago/laikago_toes_zup.urdf", "hip_angle": 0.67, "knee_angle": -1.25}
PRESETS = {"legged": {}, "laikago": LAIKAGO}


class LeggedSpec:
    """What a legged-robot system of any engine declares and checks (mixed into each)."""

    type_name = "legged"
    preset: Mapping = {}        # settings defaults of a named robot (system.type laikago)
    kinds = LEGGED_KINDS
    reasons = REASONS
    default_coordinates = DEFAULT_COORDINATES
    tunable = TUNABLE
    settings_spec = SETTINGS
    failure_spec = FAILURE

    @classmethod
    def settings_doc(cls, experiment: Experiment) -> dict:
        return {**cls.preset, **(experiment.system.settings or {})}

    @classmethod
    def check(cls, experiment: Experiment) -> tuple[dict, dict]:
        """The shared checks, then: a URDF is named, and the standing pose is given one way
        (a stance or the hip and knee angles, never a parameter the other one would ignore)."""
        settings, failure = super().check(experiment)
        if settings["urdf"] is None:
            raise ExperimentError(f"system.settings.urdf: system type {cls.type_name!r} needs the robot's URDF "
                                  "(a file, package://pkg/path.urdf or a pybullet_data path)")
        names = [p.name for p in experiment.parameters.parameters]
        stance = settings["stance_height"] is not None or "stance_height" in names
        given = cls.settings_doc(experiment)
        if not stance:
            if "toe_offset" in names or given.get("toe_offset") is not None:
                where = "parameters" if "toe_offset" in names else "system.settings.toe_offset"
                raise ExperimentError(f"{where}: toe_offset places the feet of a stance; set "
                                      "system.settings.stance_height (or make it a parameter) too")
        else:
            angles = [n for n in ("hip_angle", "knee_angle") if n in names]
            if angles:
                raise ExperimentError(f"parameters: {angles} and stance_height both set the hip and knee angles; "
                                      "with a stance they are only the solver's start: drop one")
        return settings, failure

    def check_trunk(self, tree) -> None:
        """The trunk is the URDF's root link (the floating base every engine moves) and has a mass."""
        trunk = self.settings["trunk_link"]
        if trunk is not None and trunk != tree.root:
            raise ExperimentError(f"system.settings.trunk_link: {trunk!r} is not the root link of "
                                  f"{self.settings['urdf']} ({tree.root!r}); the trunk is the floating base, so make "
                                  "it the URDF's root")
        if not tree.links[tree.root]:
            raise ExperimentError(f"system.settings.urdf: the root link {tree.root!r} has no mass (pybullet would "
                                  "pin it to the world); make the trunk, with its <inertial>, the URDF's root link")

    def fallen(self, base, fall: int, contact_links=()) -> SettleError | None:
        """The error of a robot that fell while settling (a fall predicate holds for its
        ``base``, naming the pose settings and what fired); None when ``fall`` is 0."""
        if not fall:
            return None
        reason = self.reasons[fall - 1]
        what = {"base_height": f"trunk at {base[2]:.3f} m < failure.min_base_height {self.failure['min_base_height']}",
                "roll": f"roll {base[3]:.3f} rad beyond failure.max_roll {self.failure['max_roll']}",
                "pitch": f"pitch {base[4]:.3f} rad beyond failure.max_pitch {self.failure['max_pitch']}",
                "non_foot_contact": f"{list(contact_links) or 'a link'} not in system.settings.foot_links on the "
                                    "ground"}[reason]
        stance = self.settings["stance_height"] is not None or "stance_height" in self.parameters
        pose = "stance_height, toe_offset" if stance else "hip_angle, knee_angle"
        return SettleError(f"{self.type_name}: the robot falls while settling ({what}) with parameters "
                           f"{self.parameters}; check system.settings {pose}, abduction_angle, kp, kd, max_force "
                           "(and system.dt: an explicit PD needs kd dt / the leg's inertia below 2)")
