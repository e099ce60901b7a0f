"""Damped pendulum and forced damped pendulum: a point mass ``m`` on a massless rod of
length ``l`` with joint viscous damping ``c`` (N m s/rad) under gravity ``g``:

    m l^2 theta'' = -c theta' - m g l sin(theta) + tau(t),   tau = A cos(2 pi t / T) (forced)

``theta = 0`` is hanging down. Going over the top (``|theta| > pi``) is a failure: the
pendulum then settles at another equilibrium (``theta = +-2 pi``), which is a different
state, so angles are not wrapped. The pybullet ``bullet_pendulum`` uses the same physics,
settings names and disturbance kinds, so the two cross-check each other's R*.
"""

from __future__ import annotations

import numpy as np

from ...dynamics.recovery import FailurePredicate
from ...model.options import Option
from .base import OdeSystem

PENDULUM_SETTINGS = {
    "mass": Option(1.0, positive=True, doc="point mass m (kg)"),
    "length": Option(1.0, positive=True, doc="rod length l (m)"),
    "gravity": Option(9.81, positive=True, doc="gravity g (m/s^2)"),
    "damping": Option(1.0, nonneg=True, doc="joint viscous damping c (N m s/rad)"),
    "initial_angle": Option(0.1, doc="angle the undisturbed settling starts from (rad)"),
}


class Pendulum(OdeSystem):
    """Damped pendulum with a fixed point at theta = 0 (hanging)."""

    type_name = "pendulum"
    settings_spec = PENDULUM_SETTINGS
    failure_spec = {"max_angle": Option(float(np.pi), positive=True,
                                       doc="|theta| beyond this (rad) has gone over the top")}
    offset_kinds = {"initial_angle": "theta", "initial_velocity": "theta_dot"}
    kinds = {"impulse": "angular impulse J (N m s) at the joint: theta_dot += J / (m l^2)"}
    state_names = ["theta", "theta_dot"]
    position_names = ["theta"]
    velocity_names = ["theta_dot"]

    def apply_values(self) -> None:
        v = self.values
        self.inertia = v["mass"] * v["length"] ** 2
        self.c_over_i = v["damping"] / self.inertia
        self.g_over_l = v["gravity"] / v["length"]

    def torque(self, t: float) -> float:
        return 0.0

    def rhs(self, t, y):
        theta, omega = y[:, 0], y[:, 1]
        acc = -self.c_over_i * omega - self.g_over_l * np.sin(theta) + self.torque(t) / self.inertia
        return np.stack([omega, acc], axis=1)

    def initial_state(self):
        return np.array([self.values["initial_angle"], 0.0])

    def apply_kind(self, kind, y, values, dim_index):
        if kind == "impulse":
            y[:, 1] += values / self.inertia
        else:
            super().apply_kind(kind, y, values, dim_index)

    def predicates(self):
        limit = self.failure["max_angle"]
        return [FailurePredicate("over_the_top", lambda t, y: np.abs(y[:, 0]) > limit)]


class ForcedPendulum(Pendulum):
    """Damped pendulum under a periodic joint torque ``A cos(2 pi t / T)``, ``T`` =
    ``attractor.period``: a limit cycle around the hanging position."""

    type_name = "forced_pendulum"
    settings_spec = {**PENDULUM_SETTINGS,
                     "torque_amplitude": Option(2.0, nonneg=True, doc="forcing torque amplitude A (N m)")}

    def attractor_kind(self):
        return "limit_cycle"

    def apply_values(self):
        super().apply_values()
        self.omega_drive = 2 * np.pi / self.experiment.attractor.period

    def torque(self, t):
        return self.values["torque_amplitude"] * np.cos(self.omega_drive * t)
