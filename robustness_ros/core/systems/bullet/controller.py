"""A PD joint controller that holds a fixed pose: the robot "just tries to keep its limbs
in the predefined state".

Two ways to run it (``control_mode``):

- ``torque`` (the default): explicit ``tau = kp (q* - q) - kd qd`` with ``kp`` in N m/rad and
  ``kd`` in N m s/rad, clipped to ``max_force`` (N m), sent every step with TORQUE_CONTROL
  after disabling pybullet's default velocity motors. The gains are physical design
  parameters (a joint under a static load ``T`` deflects by ``T / kp``); being explicit, high
  gains need a small enough step (docs/bullet.md: the Laikago experiments run at 1/500 s).
- ``position`` (legacy): pybullet's POSITION_CONTROL motors with ``positionGain =
  position_gain``, ``velocityGain = velocity_gain`` (pybullet's dimensionless constraint
  gains, no physical unit) and the force limit. Solved implicitly inside the constraint
  solver and set once per restore.

Extra joint torques (a disturbance) are added to tau in torque mode and applied as an
equal-and-opposite external torque pair on the joint's child and parent link in position
mode (so the motor has to fight them).
"""

from __future__ import annotations

import numpy as np
import pybullet

from .robot import Robot

CONTROL_MODES = ("torque", "position")


class PDController:
    """Holds ``target`` (joint positions, rad) on the actuated joints of ``robot``."""

    def __init__(self, robot: Robot, target, kp: float, kd: float, max_force: float, mode: str = "torque",
                 position_gain: float = 0.3, velocity_gain: float = 1.0):
        if mode not in CONTROL_MODES:
            raise ValueError(f"control mode {mode!r} is not one of {list(CONTROL_MODES)}")
        self.robot = robot
        self.client = robot.client
        self.mode = mode
        self.target = np.asarray(target, dtype=float)
        if self.target.shape != (len(robot.joints),):
            raise ValueError(f"target has {self.target.size} values, the robot {len(robot.joints)} joints")
        self.kp, self.kd, self.max_force = float(kp), float(kd), float(max_force)   # N m/rad, N m s/rad, N m
        self.position_gain, self.velocity_gain = float(position_gain), float(velocity_gain)  # position mode
        self.extra_torque: np.ndarray | None = None
        self.last_torque = np.zeros(len(robot.joints))
        n = len(robot.joints)
        self._zeros = [0.0] * n
        info = [self.client.getJointInfo(robot.body, j) for j in robot.joints]
        self._parents = [i[16] for i in info]

    def engage(self) -> None:
        """(Re-)send the motor commands: after loading and after every restoreState."""
        c, r = self.client, self.robot
        n = len(r.joints)
        if self.mode == "position":
            c.setJointMotorControlArray(r.body, r.joints, pybullet.POSITION_CONTROL,
                                        targetPositions=list(self.target), targetVelocities=self._zeros,
                                        forces=[self.max_force] * n, positionGains=[self.position_gain] * n,
                                        velocityGains=[self.velocity_gain] * n)
        else:
            c.setJointMotorControlArray(r.body, r.joints, pybullet.VELOCITY_CONTROL, forces=self._zeros)
        self.last_torque = np.zeros(n)

    def before_step(self) -> None:
        """Per-step control: torques in torque mode, the disturbance torque pair in position mode."""
        c, r = self.client, self.robot
        if self.mode == "torque":
            states = c.getJointStates(r.body, r.joints)
            q = np.fromiter((s[0] for s in states), float, len(states))
            qd = np.fromiter((s[1] for s in states), float, len(states))
            tau = self.kp * (self.target - q) - self.kd * qd
            np.clip(tau, -self.max_force, self.max_force, out=tau)
            if self.extra_torque is not None:
                tau += self.extra_torque
            self.last_torque = tau
            c.setJointMotorControlArray(r.body, r.joints, pybullet.TORQUE_CONTROL, forces=list(tau))
        elif self.extra_torque is not None:
            self._apply_torque_pairs(self.extra_torque)

    def _apply_torque_pairs(self, torque: np.ndarray) -> None:
        c, r = self.client, self.robot
        for k in np.flatnonzero(torque):
            link = r.joints[k]
            orn = c.getLinkState(r.body, link)[5]
            axis = np.array(c.getMatrixFromQuaternion(orn)).reshape(3, 3) @ r.joint_axes[k]
            moment = torque[k] * axis
            c.applyExternalTorque(r.body, link, list(moment), pybullet.WORLD_FRAME)
            c.applyExternalTorque(r.body, self._parents[k], list(-moment), pybullet.WORLD_FRAME)
