"""A damped pendulum in pybullet (``system.type: bullet_pendulum``): the cross-check of the
ODE ``pendulum`` through a full physics engine.

``urdf/pendulum.urdf`` is a point-like bob (tiny inertia) of mass ``m`` at distance ``l``
below a revolute joint, so ``m l^2 theta'' = -c theta' - m g l sin(theta)`` as in the ODE
model. ``mass`` and ``length`` are written into the bob's ``<inertial>`` when the body is
loaded; the viscous damping ``c`` is pybullet's ``jointDamping`` (an explicit
``-c theta'`` torque: measured identical to sending that torque every step). pybullet's
default link damping (0.04) is set to 0 and the default velocity motor is disabled.

Settings, disturbance kinds and failure names are the ODE pendulum's: ``theta = 0`` hangs
down, ``initial_angle``/``initial_velocity`` offset the settled state, ``impulse`` adds
``J / (m l^2)`` to the velocity, and ``|theta| > failure.max_angle`` (default pi) is
``"over_the_top"``.
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
import pybullet

from ...model.experiment import Experiment
from ...model.options import Option
from ..disturbances import KINDS, Disturbance
from ..urdf import resolve_urdf, robot_description
from .base_system import BulletSystem
from .robot import Dynamics, Robot

SETTINGS = {
    "urdf": Option("pendulum.urdf", str, doc="pendulum URDF with a link named 'bob'"),
    "mass": Option(1.0, float, positive=True, doc="kg, point mass m"),
    "length": Option(1.0, float, positive=True, doc="m, rod length l"),
    "gravity": Option(9.81, float, positive=True, doc="m/s^2"),
    "damping": Option(1.0, float, nonneg=True, doc="N m s/rad, joint viscous damping c"),
    "initial_angle": Option(0.5, float, doc="rad, where the undisturbed settling starts"),
}

FAILURE = {
    "max_angle": Option(math.pi, float, positive=True, doc="rad, |theta| beyond this went over the top"),
    "state_limit": Option(1e3, float, positive=True, doc="|theta| or |theta_dot| beyond this (or NaN) is 'nan'"),
}


def write_pendulum_urdf(template: str, mass: float, length: float, directory: str) -> str:
    """A copy of ``template`` with the bob's mass and distance (inertial and visual origins)
    set; returns its path in ``directory``."""
    tree = ET.parse(resolve_urdf(template))
    bob = tree.getroot().find("./link[@name='bob']")
    if bob is None:
        raise ValueError(f"{template}: no link named 'bob'")
    bob.find("./inertial/mass").set("value", repr(float(mass)))
    bob.find("./inertial/origin").set("xyz", f"0 0 {-length!r}")
    for visual in bob.findall("./visual"):
        geometry = visual.find("./geometry")
        origin = visual.find("./origin")
        if geometry.find("./cylinder") is not None:
            geometry.find("./cylinder").set("length", repr(float(length)))
            origin.set("xyz", f"0 0 {-length / 2!r}")
        else:
            origin.set("xyz", f"0 0 {-length!r}")
    path = os.path.join(directory, f"pendulum_m{mass:g}_l{length:g}.urdf")
    tree.write(path)
    return path


class BulletPendulum(BulletSystem):
    """The damped pendulum in pybullet; see the module docstring."""

    type_name = "bullet_pendulum"
    kinds = {k: KINDS[k] for k in ("initial_angle", "initial_velocity", "impulse")}
    reasons = ("over_the_top",)
    default_coordinates = ("theta", "theta_dot")
    tunable = ("mass", "length", "damping")
    settings_spec = SETTINGS
    failure_spec = FAILURE

    def __init__(self, experiment: Experiment):
        self.gravity = self.check(experiment)[0]["gravity"]
        self.body: int | None = None
        self.geometry: tuple[float, float] | None = None
        super().__init__(experiment)

    def build_world(self) -> None:
        self.world.on_restore(self.engage)
        self.load_body(self.settings["mass"], self.settings["length"])

    def load_body(self, mass: float, length: float) -> None:
        """(Re)load the pendulum with this bob mass and rod length."""
        if self.geometry == (mass, length):
            return
        c = self.world.client
        if self.body is not None:
            c.removeBody(self.body)
        with tempfile.TemporaryDirectory(prefix="robustness_pendulum_") as tmp:
            self.body = self.world.load(write_pendulum_urdf(self.settings["urdf"], mass, length, tmp),
                                        fixed_base=True)
        self.robot = Robot(self.world, self.body)
        self.geometry = (mass, length)

    @classmethod
    def describe(cls, experiment: Experiment, parameters) -> str:
        """The generated URDF (the bob's mass and the rod's length of ``parameters``, else the settings')."""
        settings = cls.check(experiment)[0]
        mass, length = (float(parameters.get(k, settings[k])) for k in ("mass", "length"))
        with tempfile.TemporaryDirectory(prefix="robustness_pendulum_") as tmp:
            return robot_description(write_pendulum_urdf(settings["urdf"], mass, length, tmp))

    def engage(self) -> None:
        self.robot.apply_dynamics()
        self.world.client.setJointMotorControl2(self.body, self.robot.joints[0], pybullet.VELOCITY_CONTROL, force=0.0)

    def apply_parameters(self, values: dict[str, float]) -> None:
        self.load_body(values["mass"], values["length"])
        self.inertia = values["mass"] * values["length"] ** 2
        self.robot.dynamics = Dynamics(joint_damping=values["damping"], linear_damping=0.0, angular_damping=0.0)
        self.engage()

    def reset_initial(self) -> None:
        self.robot.set_joint_positions([self.settings["initial_angle"]])

    # ---- state ----------------------------------------------------------------------

    def coordinate_names(self) -> list[str]:
        return ["theta", "theta_dot"]

    def bind_coordinates(self) -> None:
        self._index = [self.coordinate_names().index(c) for c in self.coordinates]

    def joint_names(self) -> list[str]:
        return self.robot.joint_names

    def tracked_state(self) -> np.ndarray:
        self._state = self.world.client.getJointState(self.body, 0)[:2]
        return np.array([self._state[i] for i in self._index])

    def velocities(self) -> np.ndarray:
        return np.array([self.world.client.getJointState(self.body, 0)[1]])

    def finite(self) -> bool:
        return not self.non_finite(self._state, self.failure["state_limit"])

    def predicates(self) -> int:
        return 1 if abs(self._state[0]) > self.failure["max_angle"] else 0

    def apply_disturbance(self, plan: Disturbance) -> None:
        theta, omega = self.world.client.getJointState(self.body, 0)[:2]
        omega += plan.initial_velocity + plan.impulse / self.inertia
        self.robot.set_joint_positions([theta + plan.initial_angle], [omega])

    def record_row(self, t: float) -> tuple:
        q, qd, _ = self.robot.joint_state()
        damping = self.robot.dynamics.joint_damping or 0.0
        return t, q, qd, [], -damping * qd
