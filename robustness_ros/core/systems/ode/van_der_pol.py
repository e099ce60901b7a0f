"""Van der Pol oscillator, forward (an autonomous limit cycle) and time-reversed (a stable
focus whose basin is bounded by an unstable cycle):

    forward:   x'' = mu (1 - x^2) x' - x
    reversed:  x'' = -mu (1 - x^2) x' - x

**Forward** (``van_der_pol``): every state except the unstable origin returns to the cycle,
but a disturbance shifts the phase for good, so convergence is measured by the *set* distance
to the recorded cycle (``Attractor.phase_free``). The cycle is found on the Poincare section
``x = 0, x' > 0``: settled once two successive returns agree within ``eps``; its measured
period replaces the nominal ``attractor.period``, and phase 0 (where trials start) is that
return itself, the state on the section (interpolated within the step that crosses it, so the
start does not move along the cycle with dt). Trials that land near the origin spiral out
slowly and time out. Its basin is the whole plane minus the origin: a failure there is the
workspace bound ``failure.max_position`` or that timeout, not a basin boundary.

**Reversed** (``van_der_pol_reversed``): the same orbits run backwards. The origin is a
stable focus (damping mu near it) and the forward cycle, mirrored ``x' -> -x'``, is an
unstable cycle that bounds its basin: inside, states spiral into the origin; outside, they
run away (to ``failure.divergence``, within a few seconds). R* is the distance from the origin
to that cycle, computable independently from the forward oscillator.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...model.options import Option
from .base import OdeSystem

# p = [mu, divergence, max_position, direction (+1 forward, -1 time-reversed)]


@njit
def van_der_pol_rhs(t, y, p, out):
    """x' = v, v' = direction mu (1 - x^2) v - x."""
    x, v = y[0], y[1]
    out[0] = v
    out[1] = p[3] * p[0] * (1.0 - x * x) * v - x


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
    direction = 1.0

    def attractor_kind(self):
        return "limit_cycle"

    def pack(self):
        return np.array([self.values["mu"], self.failure["divergence"], self.failure["max_position"],
                         self.direction])

    def initial_state(self):
        return np.array([self.values["initial_position"], 0.0])


class VanDerPolReversed(VanDerPol):
    """The time-reversed oscillator: a fixed point (the origin) inside an unstable cycle."""

    type_name = "van_der_pol_reversed"
    settings_spec = {
        "mu": Option(1.0, positive=True, doc="nonlinear damping mu (the origin's damping)"),
        "initial_position": Option(0.0, doc="x where the undisturbed settling starts (inside the cycle)"),
    }
    failure_spec = {
        "divergence": Option(10.0, positive=True, doc="|x| or |x'| beyond this (outside the unstable cycle, "
                                                      "whose |x'| stays below 5.1 for mu <= 3) has run away"),
        "max_position": Option(float("inf"), positive=True, doc="workspace limit: |x| beyond this is a failure"),
    }
    section = None
    direction = -1.0

    def attractor_kind(self):
        return "fixed_point"

