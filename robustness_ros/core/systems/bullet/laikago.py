"""The Laikago quadruped standing on flat ground under a PD pose controller, in pybullet
(``system.type: laikago``, ``system.settings.engine: pybullet``, the default).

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

What the experiment may say, the joints' roles and the per-step reads (upright distance, fall
predicates) are the engine-neutral legged layer's (:mod:`robustness_ros.core.systems.legged`),
shared with the MuJoCo engine.
"""

from __future__ import annotations

import numpy as np
import pybullet

from ...dynamics.attractors import Attractor
from ...dynamics.recovery import RecoveryRule
from ..disturbances import Disturbance
from ..legged.layout import LeggedLayout
from ..legged.observe import fall_code, fall_limits, upright_distance, upright_scale, within_limit
from ..legged.spec import BASE_COORDINATES, LeggedSpec
from .base_system import BulletSystem
from .controller import PDController
from .robot import Dynamics, Robot


class LaikagoSystem(LeggedSpec, BulletSystem):
    """Laikago standing under PD control in pybullet; see the module docstring."""

    # ---- world ----------------------------------------------------------------------

    def build_world(self) -> None:
        self.world.set_solver(self.settings["solver_iterations"], self.settings["substeps"])
        self.plane = self.world.load("plane.urdf")
        self.robot = Robot(self.world, self.world.load(self.settings["urdf"], (0.0, 0.0, 0.5)))
        self.layout = LeggedLayout.from_names(self.robot.joint_names, self.robot.link_names, self.settings)
        self.feet = {self.robot.link_names.index(n) for n in self.layout.foot_links}
        self.toes = tuple(self.robot.links_named(lambda n: n.startswith("toe")))
        self._torque_mask = self.layout.torque_mask
        self._base = np.zeros(12)
        st = self.settings
        self.controller = PDController(self.robot, np.zeros(len(self.robot.joints)), st["kp"], st["kd"],
                                       st["max_force"], st["control_mode"], st["position_gain"], st["velocity_gain"])
        self._upright = st["recovery"] == "upright"
        self._upright_ref = np.zeros(3)
        self._upright_scale = upright_scale(st)
        self._fall_limits = fall_limits(self.failure)
        # in upright mode the loop compares one coordinate, the largest deviation over its
        # tolerance, with 0: recovered while it stays below 1
        self._upright_target = Attractor("fixed_point", ["upright_rest"], np.zeros((1, 1)))
        self._upright_rule = RecoveryRule(1.0, self.window_steps, self.max_steps)
        self.world.on_restore(self.robot.apply_dynamics)
        self.world.on_restore(self.controller.engage)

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
        c.target = self.layout.target(values)

    def settle(self):
        attractor = super().settle()
        # the motor torques pybullet reports are those of the last step, which restoreState
        # does not bring back: remember the settled ones for each trial's first record
        self._settled_effort = self.robot.joint_state()[2]
        self.upright_state()
        self._upright_ref = self._base[2:5].copy()
        return attractor

    # ---- recovery: upright and at rest -----------------------------------------------

    def recovery(self) -> tuple[Attractor, RecoveryRule]:
        if self._upright:
            return self._upright_target, self._upright_rule
        return super().recovery()

    def trial_state(self) -> np.ndarray:
        return self.upright_state() if self._upright else self.tracked_state()

    def upright_state(self) -> np.ndarray:
        """``[d]``: :func:`~..legged.observe.upright_distance` of the base and joints now; also
        reads the base for :meth:`predicates` and :meth:`finite`."""
        c, body = self.world.client, self.robot.body
        pos, orn = c.getBasePositionAndOrientation(body)
        lin, ang = c.getBaseVelocity(body)
        self._base = np.array(pos + c.getEulerFromQuaternion(orn) + lin + ang)
        qd = max(abs(st[1]) for st in c.getJointStates(body, self.robot.joints))
        return np.array([upright_distance(self._base, qd, self._upright_ref, self._upright_scale)])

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
        base = pos + c.getEulerFromQuaternion(orn)
        base += sum(c.getBaseVelocity(self.robot.body), ()) if self._needs_twist else (0.0,) * 6
        self._base = np.array(base)
        tracked = [base[i] for i in self._base_index]
        if self._joint_index:
            q = self.robot.joint_state()[0]
            tracked += [q[i] for i in self._joint_index]
        return np.array(tracked)

    def velocities(self) -> np.ndarray:
        return np.concatenate([self.robot.base_twist(), self.robot.joint_state()[1]])

    def finite(self) -> bool:
        return within_limit(self._base, self.failure["state_limit"])

    def predicates(self) -> int:
        contact = self.failure["non_foot_contact"] and any(
            cp[3] not in self.feet and cp[8] <= 0.0
            for cp in self.world.client.getContactPoints(bodyA=self.robot.body, bodyB=self.plane))
        return fall_code(self._base, contact, self._fall_limits)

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
                c.applyExternalForce(self.robot.body, -1, plan.push.tolist(), self._base[:3].tolist(),
                                     pybullet.WORLD_FRAME)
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
