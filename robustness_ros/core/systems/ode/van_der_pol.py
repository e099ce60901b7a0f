"""Van der Pol oscillator, an autonomous limit cycle:

    x'' = mu (1 - x^2) x' - x

Every state except the unstable origin returns to the cycle, but a disturbance shifts the
phase for good, so convergence is measured by the *set* distance to the recorded cycle
(``Attractor.phase_free``). The cycle is found on the Poincare section ``x = 0, x' > 0``:
settled once two successive returns agree within ``eps``; its measured period replaces the
nominal ``attractor.period``, and phase 0 (where trials start) is that return itself, the
state on the section (interpolated within the step that crosses it, so the start does not
move along the cycle with dt).
Trials that land near the origin spiral out slowly and time out: the failing set is a
small disc around the disturbance that maps the phase-0 state onto the origin.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...model.options import Option
from .base import OdeSystem

# p = [mu, divergence, max_position]


@njit
def van_der_pol_rhs(t, y, p, out):
    """x' = v, v' = mu (1 - x^2) v - x."""
    x, v = y[0], y[1]
    out[0] = v
    out[1] = p[0] * (1.0 - x * x) * v - x


@njit
def van_der_pol_predicates(t, y, p):
    """1 (diverged): |x| or |x'| > divergence; 2 (out_of_workspace): |x| > max_position."""
    if max(abs(y[0]), abs(y[1])) > p[1]:
        return 1
    if abs(y[0]) > p[2]:
        return 2
    return 0


class VanDerPol(OdeSystem):
    type_name = "van_der_pol"
    settings_spec = {
        "mu": Option(1.0, positive=True, doc="nonlinear damping mu"),
        "initial_position": Option(0.5, doc="x where the undisturbed settling starts"),
    }
    failure_spec = {
        "divergence": Option(100.0, positive=True, doc="|x| or |x'| beyond this counts as diverged"),
        "max_position": Option(float("inf"), positive=True, doc="workspace limit: |x| beyond this is a failure"),
    }
    offset_kinds = {"initial_position": "x", "initial_velocity": "x_dot"}
    state_names = ["x", "x_dot"]
    position_names = ["x"]
    velocity_names = ["x_dot"]
    rhs = staticmethod(van_der_pol_rhs)
    predicates = staticmethod(van_der_pol_predicates)
    reasons = ("diverged", "out_of_workspace")
    section = "x"

    def attractor_kind(self):
        return "limit_cycle"

    def pack(self):
        return np.array([self.values["mu"], self.failure["divergence"], self.failure["max_position"]])

    def initial_state(self):
        return np.array([self.values["initial_position"], 0.0])
