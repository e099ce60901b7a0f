"""Mass on a softening spring with viscous damping: a fixed point with a finite basin.

    m x'' = -c x' - k x (1 - x^2 / a^2)

The potential ``V = k x^2 / 2 - k x^4 / (4 a^2)`` has barriers at ``x = +-a`` (height
``k a^2 / 4``); beyond them the spring pushes outward and the mass escapes. Known exactly:
released from rest (pure displacement) it recovers iff ``|x0| < a``; every start with energy
below the barrier recovers. Once ``|x| > a`` while moving outward, escape is certain (the
outward force only grows and at ``x' = 0`` the acceleration is outward), which ends a trial.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...model.options import Option
from .base import OdeSystem

# p = [k / m, c / m, 1 / a^2, a, divergence]


@njit
def mass_spring_rhs(t, y, p, out):
    """x' = v, v' = -(c / m) v - (k / m) x (1 - x^2 / a^2)."""
    x, v = y[0], y[1]
    out[0] = v
    out[1] = -p[1] * v - p[0] * x * (1.0 - x * x * p[2])


@njit
def mass_spring_predicates(t, y, p):
    """1 (escaped): past a barrier and moving outward; 2 (diverged): |x| > divergence."""
    if abs(y[0]) > p[3] and y[0] * y[1] >= 0:
        return 1
    if abs(y[0]) > p[4]:
        return 2
    return 0


class MassSpring(OdeSystem):
    type_name = "mass_spring"
    settings_spec = {
        "mass": Option(1.0, positive=True, doc="mass m (kg)"),
        "stiffness": Option(4.0, positive=True, doc="spring constant k near x = 0 (N/m)"),
        "damping": Option(0.8, nonneg=True, doc="viscous damping c (N s/m)"),
        "barrier": Option(1.0, positive=True, doc="barrier position a (m): the spring softens to 0 there"),
        "initial_position": Option(0.2, doc="where the undisturbed settling starts (m)"),
    }
    failure_spec = {"divergence": Option(100.0, positive=True, doc="|x| beyond this (m) counts as diverged")}
    offset_kinds = {"initial_position": "x", "initial_velocity": "x_dot"}
    kinds = {"impulse": "impulse p (N s): x_dot += p / m"}
    state_names = ["x", "x_dot"]
    position_names = ["x"]
    velocity_names = ["x_dot"]

    rhs = staticmethod(mass_spring_rhs)
    predicates = staticmethod(mass_spring_predicates)
    reasons = ("escaped", "diverged")

    def pack(self):
        v = self.values
        return np.array([v["stiffness"] / v["mass"], v["damping"] / v["mass"], 1.0 / v["barrier"] ** 2, v["barrier"],
                         self.failure["divergence"]])

    def initial_state(self):
        return np.array([self.values["initial_position"], 0.0])

    def apply_kind(self, kind, y, values, dim_index):
        if kind == "impulse":
            y[:, 1] += values / self.values["mass"]
        else:
            super().apply_kind(kind, y, values, dim_index)
