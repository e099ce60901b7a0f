"""Van der Pol oscillator, an autonomous limit cycle:

    x'' = mu (1 - x^2) x' - x

Every state except the unstable origin returns to the cycle, but a disturbance shifts the
phase for good, so convergence is measured by the *set* distance to the recorded cycle
(``Attractor.phase_free``). The cycle is found on the Poincare section ``x = 0, x' > 0``:
settled once two successive returns agree within ``eps``; its measured period replaces the
nominal ``attractor.period``, and phase 0 (where trials start) is a return to the section.
Trials that land near the origin spiral out slowly and time out: the failing set is a
small disc around the disturbance that maps the phase-0 state onto the origin.
"""

from __future__ import annotations

import numpy as np

from ...dynamics.attractors import Attractor, rmse
from ...dynamics.recovery import FailurePredicate
from ...model.experiment import ExperimentError
from ...model.options import Option
from .base import OdeSystem
from .integrate import rk4_step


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

    def attractor_kind(self):
        return "limit_cycle"

    def rhs(self, t, y):
        x, v = y[:, 0], y[:, 1]
        return np.stack([v, self.values["mu"] * (1.0 - x * x) * v - x], axis=1)

    def initial_state(self):
        return np.array([self.values["initial_position"], 0.0])

    def predicates(self):
        bound = self.failure["divergence"]
        limit = self.failure["max_position"]
        return [FailurePredicate("diverged", lambda t, y: np.max(np.abs(y), axis=1) > bound),
                FailurePredicate("out_of_workspace", lambda t, y: np.abs(y[:, 0]) > limit)]

    def _settle_limit_cycle(self):
        cfg = self.experiment.attractor
        y = self.initial_state()[None, :].astype(float)
        last_return = None            # (time, interpolated state) of the previous section crossing
        for k in range(self._settle_steps()):
            y_next = rk4_step(self.rhs, k * self.dt, y, self.dt)
            if y[0, 0] < 0.0 <= y_next[0, 0]:
                frac = -y[0, 0] / (y_next[0, 0] - y[0, 0])
                t_cross = (k + frac) * self.dt
                x_cross = y[0] + frac * (y_next[0] - y[0])
                if last_return is not None and rmse(x_cross, last_return[1]) < cfg.eps:
                    period = t_cross - last_return[0]
                    break
                last_return = (t_cross, x_cross)
            y = y_next
        else:
            raise ExperimentError(f"attractor.settle_time: the Van der Pol cycle did not settle within "
                                  f"{cfg.settle_time} s (eps {cfg.eps}) for {self._describe_values()}")
        start = y_next[0].copy()                      # first step past the section: phase 0
        m = int(np.ceil(period / self.dt))
        cycle = self._record_from(start, m)
        self.attractor = Attractor("limit_cycle", list(self.coordinates), cycle[:, self.tracked], period_steps=m,
                                   found_at=(k + 1) * self.dt, phase_free=True,
                                   info={"period": period, "nominal_period": cfg.period})
        self.start_state = start
        self.start_time = 0.0

    def _record_from(self, y0: np.ndarray, steps: int) -> np.ndarray:
        y = y0[None, :]
        out = np.empty((steps, y0.shape[0]))
        for k in range(steps):
            out[k] = y[0]
            y = rk4_step(self.rhs, k * self.dt, y, self.dt)
        return out
