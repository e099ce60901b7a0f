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
