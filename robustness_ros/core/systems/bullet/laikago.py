"""The Laikago quadruped standing on flat ground under a PD pose controller
(``system.type: laikago``).

The robot (``pybullet_data``'s z-up ``laikago/laikago_toes_zup.urdf``) is placed on the
plane in its standing pose and left to settle; the attractor is the standing fixed point
of the base coordinates (``base_z``, ``roll``, ``pitch`` and the base's linear velocity by default).

A trial fails when the robot tips over: the base is too low, rolls or pitches too far, touches
the ground with anything but the toes, or the state blows up. It *recovers* (``recovery:
upright``, the default) when it stands upright and at rest again, wherever its feet ended up:
base height, roll and pitch within the ``upright_*`` tolerances of the settled values and the
base and joint speeds below the ``rest_*`` ones, for ``attractor.window`` s. The distance the
trial loop sees is the largest of those deviations over its tolerance (dimensionless, < 1
inside), so it is finite for every trial. ``recovery: attractor`` is the shared rule instead:
within ``attractor.eps`` (RMSE) of the settled ``attractor.coordinates``.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet

from ...dynamics.attractors import Attractor
from ...dynamics.distance import wrap
from ...dynamics.recovery import RecoveryRule
from ...model.experiment import ExperimentError
from ...model.options import Option
from .base_system import BulletSystem
from .controller import CONTROL_MODES, PDController
from .disturbances import KINDS, Disturbance
from .robot import Dynamics, Robot

BASE_COORDINATES = ("base_x", "base_y", "base_z", "roll", "pitch", "yaw",
                    "base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz")

SETTINGS = {
    "urdf": Option("laikago/laikago_toes_zup.urdf", str, doc="robot URDF (pybullet_data or urdf/)"),
    "control_mode": Option("torque", str, choices=CONTROL_MODES, doc="PD torques (SI gains) or legacy pybullet motors"),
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
    "joint_damping": Option(0.0, float, nonneg=True, doc="N m s/rad, pybullet joint damping of every joint"),
    "push_duration": Option(0.1, float, positive=True, doc="s, how long push_* forces act"),
    "shake_duration": Option(2.0, float, positive=True, doc="s, how long the ground shakes"),
    "shake_axis": Option("x", str, choices=("x", "y", "z"), doc="direction of the ground motion"),
    "shake_amplitude": Option(0.0, float, nonneg=True, doc="m, used when D has only shake_frequency"),
    "shake_frequency": Option(0.0, float, nonneg=True, doc="Hz, used when D has only shake_amplitude"),
    "foot_links": Option(None, list, items=str, doc="links allowed to touch the ground (default: toes and lower legs)"),
    "torque_joints": Option(None, list, items=str, doc="joints a joint_torque disturbance acts on (default: the knees)"),
    "torque_duration": Option(0.2, float, positive=True, doc="s, how long joint_torque acts"),
    "solver_iterations": Option(50, int, positive=True, doc="pybullet constraint-solver iterations per step"),
    "substeps": Option(1, int, positive=True, doc="pybullet sub-steps per step of system.dt"),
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


class LaikagoSystem(BulletSystem):
    """Laikago standing under PD control; see the module docstring."""

    type_name = "laikago"
    kinds = {k: KINDS[k] for k in ("push_x", "push_y", "push_z", "drop_height", "drop_velocity", "drop_pitch",
                                   "shake_amplitude", "shake_frequency", "joint_torque")}
    reasons = ("base_height", "roll", "pitch", "non_foot_contact")
    default_coordinates = ("base_z", "roll", "pitch", "base_vx", "base_vy", "base_vz")
    tunable = TUNABLE
    settings_spec = SETTINGS
    failure_spec = FAILURE

    # ---- world ----------------------------------------------------------------------

    def build_world(self) -> None:
        self.world.set_solver(self.settings["solver_iterations"], self.settings["substeps"])
        self.plane = self.world.load("plane.urdf")
        self.robot = Robot(self.world, self.world.load(self.settings["urdf"], (0.0, 0.0, 0.5)))
        names = self.robot.joint_names
        foot_links = self.settings["foot_links"]
        if foot_links is None:
            foot_links = [n for n in self.robot.link_names if n.startswith("toe") or n.endswith("lower_leg")]
        unknown = [n for n in foot_links if n not in self.robot.link_names]
        if unknown:
            raise ExperimentError(f"system.settings.foot_links: unknown link(s) {unknown}; links: {self.robot.link_names}")
        self.feet = {self.robot.link_names.index(n) for n in foot_links}
        self.toes = tuple(self.robot.links_named(lambda n: n.startswith("toe")))
        self._pose_slots = [self._slot(n) for n in names]
        torque_joints = self.settings["torque_joints"]
        if torque_joints is None:
            torque_joints = [n for n, s in zip(names, self._pose_slots, strict=True) if s == "knee_angle"]
        unknown = [j for j in torque_joints if j not in names]
        if unknown:
            raise ExperimentError(f"system.settings.torque_joints: unknown joint(s) {unknown}; joints: {names}")
        self._torque_mask = np.array([n in torque_joints for n in names], dtype=float)
        self._base = (0.0,) * 6
        st = self.settings
        self.controller = PDController(self.robot, np.zeros(len(names)), st["kp"], st["kd"], st["max_force"],
                                       st["control_mode"], st["position_gain"], st["velocity_gain"])
        self._upright = st["recovery"] == "upright"
        self._upright_ref = (0.0, 0.0, 0.0)
        self._upright_scale = (1.0 / st["upright_height_tolerance"], 1.0 / st["upright_tilt_tolerance"],
                               1.0 / st["rest_speed"], 1.0 / st["rest_angular_speed"], 1.0 / st["rest_joint_speed"])
        # in upright mode the loop compares one coordinate, the largest deviation over its
        # tolerance, with 0: recovered while it stays below 1
        self._upright_target = Attractor("fixed_point", ["upright_rest"], np.zeros((1, 1)))
        self._upright_rule = RecoveryRule(1.0, self.window_steps, self.max_steps)
        self.world.on_restore(self.robot.apply_dynamics)
        self.world.on_restore(self.controller.engage)

    @staticmethod
    def _slot(joint_name: str) -> str:
        if "hip_motor_2_chassis" in joint_name:
            return "abduction_angle"
        if "upper_leg_2_hip_motor" in joint_name:
            return "hip_angle"
        if "lower_leg_2_upper_leg" in joint_name:
            return "knee_angle"
        raise ExperimentError(f"system.settings.urdf: joint {joint_name!r} is not a Laikago leg joint")

    def apply_parameters(self, values: dict[str, float]) -> None:
        r = self.robot
        scale = values["mass_scale"]
        masses = {link: r.urdf_mass(link) * scale for link in range(len(r.link_names))}
        masses[-1] = values["base_mass"] * scale
        r.set_dynamics(Dynamics(masses=masses, joint_damping=values["joint_damping"],
                                lateral_friction=values["foot_friction"], friction_links=tuple(sorted(self.feet))))
        c = self.controller
        c.kp, c.kd, c.max_force = values["kp"], values["kd"], values["max_force"]
        c.position_gain, c.velocity_gain = values["position_gain"], values["velocity_gain"]
        c.target = np.array([values[s] for s in self._pose_slots])

    def settle(self):
        attractor = super().settle()
        # the motor torques pybullet reports are those of the last step, which restoreState
        # does not bring back: remember the settled ones for each trial's first record
        self._settled_effort = self.robot.joint_state()[2]
        self.upright_state()
        self._upright_ref = tuple(self._base[2:5])
        return attractor

    # ---- recovery: upright and at rest -----------------------------------------------

    def recovery(self) -> tuple[Attractor, RecoveryRule]:
        if self._upright:
            return self._upright_target, self._upright_rule
        return super().recovery()

    def trial_state(self) -> np.ndarray:
        return self.upright_state() if self._upright else self.tracked_state()

    def upright_state(self) -> np.ndarray:
        """``[d]``: the largest of |base_z - z*|, |roll - roll*|, |pitch - pitch*|, base speed,
        base angular speed and joint speeds, each over its tolerance (settled values ``*``);
        also reads the base for :meth:`predicates` and :meth:`finite`."""
        c, body = self.world.client, self.robot.body
        pos, orn = c.getBasePositionAndOrientation(body)
        lin, ang = c.getBaseVelocity(body)
        self._base = pos + c.getEulerFromQuaternion(orn) + lin + ang
        b, ref, s = self._base, self._upright_ref, self._upright_scale
        qd = max(abs(st[1]) for st in c.getJointStates(body, self.robot.joints))
        d = max(abs(b[2] - ref[0]) * s[0], abs(wrap(b[3] - ref[1])) * s[1], abs(wrap(b[4] - ref[2])) * s[1],
                math.sqrt(b[6] * b[6] + b[7] * b[7] + b[8] * b[8]) * s[2],
                math.sqrt(b[9] * b[9] + b[10] * b[10] + b[11] * b[11]) * s[3], qd * s[4])
        return np.array([d])

    def reset_initial(self) -> None:
        self.world.client.setGravity(0.0, 0.0, -self.gravity)
        self.robot.set_joint_positions(self.controller.target)
        self.robot.place_on_ground()
        self.controller.extra_torque = None
        self.controller.engage()

    # ---- state ----------------------------------------------------------------------

    def coordinate_names(self) -> list[str]:
        return list(BASE_COORDINATES) + self.robot.joint_names

    def bind_coordinates(self) -> None:
        self._base_index = [BASE_COORDINATES.index(c) for c in self.coordinates if c in BASE_COORDINATES]
        self._needs_twist = any(i >= 6 for i in self._base_index)
        self._joint_index = [self.robot.joint_names.index(c) for c in self.coordinates if c in self.robot.joint_names]

    def joint_names(self) -> list[str]:
        return self.robot.joint_names

    def tracked_state(self) -> np.ndarray:
        c = self.world.client
        pos, orn = c.getBasePositionAndOrientation(self.robot.body)
        self._base = pos + c.getEulerFromQuaternion(orn)
        if self._needs_twist:
            lin, ang = c.getBaseVelocity(self.robot.body)
            self._base += lin + ang
        base = [self._base[i] for i in self._base_index]
        if self._joint_index:
            q = self.robot.joint_state()[0]
            base += [q[i] for i in self._joint_index]
        return np.array(base)

    def velocities(self) -> np.ndarray:
        return np.concatenate([self.robot.base_twist(), self.robot.joint_state()[1]])

    def finite(self) -> bool:
        return not self.non_finite(self._base, self.failure["state_limit"])

    def predicates(self) -> int:
        f = self.failure
        z, roll, pitch = self._base[2:5]
        if z < f["min_base_height"]:
            return 1
        if abs(roll) > f["max_roll"]:
            return 2
        if abs(pitch) > f["max_pitch"]:
            return 3
        if f["non_foot_contact"]:
            for cp in self.world.client.getContactPoints(bodyA=self.robot.body, bodyB=self.plane):
                if cp[3] not in self.feet and cp[8] <= 0.0:
                    return 4
        return 0

    # ---- disturbances ---------------------------------------------------------------

    def apply_disturbance(self, plan: Disturbance) -> None:
        c, body = self.world.client, self.robot.body
        if plan.drop_height or plan.drop_velocity or plan.drop_pitch:
            pos, orn = c.getBasePositionAndOrientation(body)
            lift = plan.drop_height
            if plan.drop_pitch:
                # tilt the trunk (legs as settled) about the world y axis, then lift it so its
                # lowest point is where the settled robot's was, plus drop_height
                low = self.robot.lowest_point()
                roll, pitch, yaw = c.getEulerFromQuaternion(orn)
                orn = c.getQuaternionFromEuler([roll, pitch + plan.drop_pitch, yaw])
                c.resetBasePositionAndOrientation(body, pos, orn)
                lift += low - self.robot.lowest_point()
            c.resetBasePositionAndOrientation(body, [pos[0], pos[1], pos[2] + lift], orn)
            lin, ang = c.getBaseVelocity(body)
            c.resetBaseVelocity(body, [lin[0], lin[1], lin[2] - plan.drop_velocity], ang)
        if plan.torque_steps:
            self.controller.extra_torque = plan.joint_torque * self._torque_mask
        self.trial_state()

    def before_step(self, plan: Disturbance | None, step: int) -> None:
        if plan is not None and step <= plan.forcing_steps and plan.forcing_steps:
            c = self.world.client
            if step < plan.push_steps:
                c.applyExternalForce(self.robot.body, -1, plan.push.tolist(), self._base[:3], pybullet.WORLD_FRAME)
            if step < plan.shake_steps:
                g = [0.0, 0.0, -self.gravity]
                g[plan.shake_axis] -= plan.ground_acceleration(step, self.dt)
                c.setGravity(*g)
            elif step == plan.shake_steps and step:
                c.setGravity(0.0, 0.0, -self.gravity)
            if step == plan.torque_steps and step:
                self.controller.extra_torque = None
        if self.controller.mode == "torque" or self.controller.extra_torque is not None:
            self.controller.before_step()

    def record_row(self, t: float) -> tuple:
        q, qd, tau = self.robot.joint_state()
        if t == 0.0:
            tau = self._settled_effort.copy()
        if self.controller.mode == "torque":
            tau = self.controller.last_torque.copy()
        return t, q, qd, self.robot.base_pose(), tau
