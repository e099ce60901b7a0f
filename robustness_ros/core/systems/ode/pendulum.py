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
from numba import njit

from ...model.options import Option
from .base import OdeSystem

PENDULUM_SETTINGS = {
    "mass": Option(1.0, positive=True, doc="point mass m (kg)"),
    "length": Option(1.0, positive=True, doc="rod length l (m)"),
    "gravity": Option(9.81, positive=True, doc="gravity g (m/s^2)"),
    "damping": Option(1.0, nonneg=True, doc="joint viscous damping c (N m s/rad)"),
    "initial_angle": Option(0.1, doc="angle the undisturbed settling starts from (rad)"),
}

# p = [c / I, g / l, I, torque amplitude A, drive angular frequency 2 pi / T, max_angle]


@njit
def pendulum_rhs(t, y, p, out):
    """theta' = omega, omega' = -(c / I) omega - (g / l) sin(theta) + A cos(w t) / I."""
    omega = y[1]
    out[0] = omega
    acc = -p[0] * omega - p[1] * np.sin(y[0])
    if p[3] != 0.0:
        acc = acc + p[3] * np.cos(p[4] * t) / p[2]
    out[1] = acc


@njit
def pendulum_predicates(t, y, p):
    """1 (over_the_top) once |theta| > max_angle."""
    if abs(y[0]) > p[5]:
        return 1
    return 0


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

    rhs = staticmethod(pendulum_rhs)
    predicates = staticmethod(pendulum_predicates)
    reasons = ("over_the_top",)

    def apply_values(self) -> None:
        v = self.values
        self.inertia = v["mass"] * v["length"] ** 2

    def torque(self) -> tuple[float, float]:
        """Forcing amplitude A (N m) and angular frequency (rad/s): none."""
        return 0.0, 0.0

    def pack(self):
        v = self.values
        amplitude, omega = self.torque()
        return np.array([v["damping"] / self.inertia, v["gravity"] / v["length"], self.inertia, amplitude, omega,
                         self.failure["max_angle"]])

    def initial_state(self):
        return np.array([self.values["initial_angle"], 0.0])

    def apply_kind(self, kind, y, values, dim_index):
        if kind == "impulse":
            y[:, 1] += values / self.inertia
        else:
            super().apply_kind(kind, y, values, dim_index)


class ForcedPendulum(Pendulum):
    """Damped pendulum under a periodic joint torque ``A cos(2 pi t / T)``, ``T`` =
    ``attractor.period``: a limit cycle around the hanging position."""

    type_name = "forced_pendulum"
    settings_spec = {**PENDULUM_SETTINGS,
                     "torque_amplitude": Option(2.0, nonneg=True, doc="forcing torque amplitude A (N m)")}

    def attractor_kind(self):
        return "limit_cycle"

    def torque(self):
        return self.values["torque_amplitude"], 2 * np.pi / self.experiment.attractor.period
