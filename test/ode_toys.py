"""Small ODE systems for tests, written as a user would write one (docs/ode_systems.md)."""

import numpy as np
from numba import njit

from robustness_ros.core.model.options import Option
from robustness_ros.core.systems.ode import OdeSystem


@njit
def logistic_rhs(t, y, p, out):         # y' into out; p = self.pack()
    out[0] = -p[0] * y[0] * (1.0 - y[0] / p[1])


@njit
def logistic_predicates(t, y, p):       # 0, or j for the j-th of `reasons`
    return 1 if y[0] > p[2] else 0


class Logistic(OdeSystem):
    """x' = -r x (1 - x / b): the origin's basin is x < b; beyond b the state runs away."""

    type_name = "logistic"
    settings_spec = {"rate": Option(1.0, positive=True), "barrier": Option(1.0, positive=True)}
    failure_spec = {"divergence": Option(10.0, positive=True)}
    offset_kinds = {"initial_offset": "x"}          # disturbance kind -> state it offsets
    state_names = ["x"]
    position_names = ["x"]                          # velocity_names = None: x' comes from rhs
    rhs = staticmethod(logistic_rhs)
    predicates = staticmethod(logistic_predicates)
    reasons = ("diverged",)

    def pack(self):
        return np.array([self.values["rate"], self.values["barrier"], self.failure["divergence"]])


@njit
def decay_rhs(t, y, p, out):
    for i in range(y.shape[0]):
        out[i] = -p[0] * y[i]


@njit
def no_predicates(t, y, p):
    return 0


@njit
def driven_relaxation_rhs(t, y, p, out):
    """x' = -k (x - c - A cos(w t)), y' = -k y."""
    out[0] = -p[0] * (y[0] - p[1] - p[2] * np.cos(p[3] * t))
    out[1] = -p[0] * y[1]


@njit
def barrier_predicates(t, y, p):
    return 1 if abs(y[0]) > p[4] else 0


class DrivenRelaxation(OdeSystem):
    """x relaxes at rate k towards a driven target c + A cos(w t), w = 2 pi / attractor.period;
    y relaxes to 0. Its cycle is x_c(t) = c + A k / sqrt(k^2 + w^2) cos(w t - atan(w / k)), and
    |x| > barrier b fails. With the target inside the barriers (|c| + A < b) a state inside
    them never crosses them (x' points inward there), so an offset d of x at phase t fails iff
    |x_c(t) + d| > b: R*(t) = (b - |x_c(t)|) / (bound of d), which depends on the phase."""

    type_name = "driven_relaxation"
    settings_spec = {"rate": Option(5.0, positive=True), "bias": Option(-0.3), "amplitude": Option(1.0),
                     "barrier": Option(1.5, positive=True)}
    offset_kinds = {"offset_x": "x", "offset_y": "y"}
    state_names = ["x", "y"]
    position_names = ["x", "y"]
    rhs = staticmethod(driven_relaxation_rhs)
    predicates = staticmethod(barrier_predicates)
    reasons = ("over_barrier",)

    def attractor_kind(self):
        return "limit_cycle"

    def pack(self):
        v = self.values
        return np.array([v["rate"], v["bias"], v["amplitude"], 2 * np.pi / self.experiment.attractor.period,
                         v["barrier"]])

    def cycle_x(self, phase: float) -> float:
        """x on the cycle at ``phase`` (a fraction of the period), in closed form."""
        v, w = self.values, 2 * np.pi / self.experiment.attractor.period
        k = v["rate"]
        return v["bias"] + v["amplitude"] * k / np.hypot(k, w) * np.cos(2 * np.pi * phase - np.arctan2(w, k))


@njit
def spiral_rhs(t, y, p, out):
    """x'' = 2 s x' - w^2 x: a spiral at the origin whose amplitude grows as exp(s t)."""
    out[0] = y[1]
    out[1] = 2.0 * p[0] * y[1] - p[1] * p[1] * y[0]


@njit
def spiral_predicates(t, y, p):
    return 1 if abs(y[0]) > p[2] else 0


class Spiral(OdeSystem):
    """x'' = 2 s x' - w^2 x with |x| > barrier a failure. The origin is a fixed point whose
    eigenvalues are s +- i sqrt(w^2 - s^2): for s > 0 every disturbance's amplitude grows as
    exp(s t) (slowly for small s: a weakly unstable state a short trial calls recovered), for
    s < 0 it decays. ``probe = None`` in :class:`SpiralWithoutProbe` hides the probe support."""

    type_name = "spiral"
    settings_spec = {"growth": Option(0.05), "omega": Option(1.0, positive=True),
                     "barrier": Option(1.0, positive=True)}
    offset_kinds = {"offset_x": "x", "offset_v": "v"}
    state_names = ["x", "v"]
    position_names = ["x"]
    velocity_names = ["v"]
    rhs = staticmethod(spiral_rhs)
    predicates = staticmethod(spiral_predicates)
    reasons = ("over_barrier",)

    def pack(self):
        v = self.values
        return np.array([v["growth"], v["omega"], v["barrier"]])


class SpiralWithoutProbe(Spiral):
    """:class:`Spiral` as a system that cannot run probe trials (e.g. an external simulator)."""

    probe = None


@njit
def creeping_spiral_rhs(t, y, p, out):
    """The spiral, and z' = c + l z: a coordinate that creeps at rate c (l = 0) whatever is done."""
    spiral_rhs(t, y, p, out)
    out[2] = p[3] + p[4] * y[2]


class CreepingSpiral(Spiral):
    """:class:`Spiral` with a third state z' = c + l z (``creep`` c, ``drift_rate`` l): with
    l = 0 the settled state creeps at c (slow enough to settle on: |c| < eps), undisturbed or
    not, and a disturbance of x or v leaves z alone, so the spiral's growth decides stability;
    the creep is the same for every trajectory (a legged robot on pybullet creeps like this:
    docs/core.md). With l > 0 the settled state itself drifts away as exp(l t): unstable."""

    type_name = "creeping_spiral"
    settings_spec = {**Spiral.settings_spec, "creep": Option(1e-4), "drift_rate": Option(0.0)}
    state_names = ["x", "v", "z"]
    position_names = ["x", "z"]
    velocity_names = None
    rhs = staticmethod(creeping_spiral_rhs)

    def pack(self):
        return np.append(super().pack(), [self.values["creep"], self.values["drift_rate"]])
