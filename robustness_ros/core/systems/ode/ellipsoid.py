"""An ODE in any dimension ``d`` whose basin of the origin is exactly an ellipsoid:

    x_i' = -x_i (1 - s(x)),   s(x) = sum_i (x_i / a_i)^2

Then ``s' = 2 s (s - 1)``: inside the ellipsoid ``s < 1`` the state decays to 0, on it every
point is an equilibrium, outside ``s`` blows up in finite time. So the minimal radius is
known in closed form: with disturbance ``x_i = u_i * b_i`` (``b_i`` the bound on that side),
``R* = min_i a_i / b_i`` over both sides of every disturbed axis. ``s > failure.divergence``
(> 1) ends a trial as diverged: it can never come back.

Design parameter ``shape`` sets ``a_1 = shape`` and ``a_2 = shape_sum - shape``; with bounds
``b_1, b_2`` the robust optimum is ``shape* = shape_sum b_1 / (b_1 + b_2)`` with
``R* = shape_sum / (b_1 + b_2)`` (if the other axes allow it). Parameters ``axis_<i>``
(1-based) set single semi-axes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...model.experiment import ExperimentError
from ...model.options import Option
from .base import OdeSystem

MAX_AXES = 16
# p = [divergence, 1 / a_1^2, ..., 1 / a_d^2]


@njit
def _level(y, p):
    s = 0.0
    for i in range(y.shape[0]):
        s += y[i] * y[i] * p[1 + i]
    return s


@njit
def ellipsoid_rhs(t, y, p, out):
    """x_i' = -x_i (1 - s(x))."""
    g = 1.0 - _level(y, p)
    for i in range(y.shape[0]):
        out[i] = -y[i] * g


@njit
def ellipsoid_predicates(t, y, p):
    """1 (diverged) once s(x) > divergence."""
    return 1 if _level(y, p) > p[0] else 0


class Ellipsoid(OdeSystem):
    type_name = "ellipsoid"
    settings_spec = {
        "dim": Option(None, int, positive=True, doc="state dimension d (default: number of disturbances)"),
        "axes": Option(None, list, positive=True, doc="semi-axes a_i (default all 1)"),
        "shape": Option(None, positive=True, doc="a_1 = shape, a_2 = shape_sum - shape (optional)"),
        "shape_sum": Option(2.0, positive=True, doc="a_1 + a_2 when shape is set"),
        **{f"axis_{i}": Option(None, positive=True, doc=f"semi-axis a_{i} (optional)") for i in range(1, MAX_AXES + 1)},
    }
    failure_spec = {"divergence": Option(4.0, positive=True, doc="s(x) beyond this counts as diverged (> 1)")}
    kinds = {"initial_offset": "the k-th initial_offset disturbance offsets x_k"}
    rhs = staticmethod(ellipsoid_rhs)
    predicates = staticmethod(ellipsoid_predicates)
    reasons = ("diverged",)

    def configure(self):
        d_dist = sum(1 for dim in self.space.dimensions if dim.kind == "initial_offset")
        d = self.settings["dim"] or max(d_dist, len(self.settings["axes"] or []), 1)
        if d_dist > d:
            raise ExperimentError(f"system.settings.dim: {d} is smaller than the {d_dist} initial_offset disturbances")
        if self.settings["axes"] is not None and len(self.settings["axes"]) != d:
            raise ExperimentError(f"system.settings.axes: {len(self.settings['axes'])} semi-axes for dim {d}")
        if self.failure["divergence"] <= 1.0:
            raise ExperimentError(f"failure.divergence: must be > 1 (outside the ellipsoid), got "
                                  f"{self.failure['divergence']}")
        self.d = d
        self.state_names = [f"x{i}" for i in range(1, d + 1)]
        self.position_names = list(self.state_names)
        self.velocity_names = None
        self.offset_index = {}
        for j, dim in enumerate(self.space.dimensions):
            if dim.kind == "initial_offset":
                self.offset_index[j] = len(self.offset_index)

    def tunable(self):
        return ["shape"] + [f"axis_{i}" for i in range(1, self.d + 1)]

    def semi_axes(self) -> np.ndarray:
        """The semi-axes a_i for the current values."""
        v = self.values
        a = np.array(v["axes"] if v["axes"] is not None else [1.0] * self.d, dtype=float)
        if v["shape"] is not None:
            if self.d < 2:
                raise ExperimentError("system.settings.shape: needs dim >= 2 (it sets a_1 and a_2)")
            if not 0 < v["shape"] < v["shape_sum"]:
                raise ExperimentError(f"system.settings.shape: {v['shape']} must lie in (0, shape_sum = "
                                      f"{v['shape_sum']})")
            a[0], a[1] = v["shape"], v["shape_sum"] - v["shape"]
        for i in range(1, self.d + 1):
            if v.get(f"axis_{i}") is not None:
                a[i - 1] = v[f"axis_{i}"]
        return a

    def apply_values(self):
        self.a = self.semi_axes()
        self.inv_a2 = 1.0 / self.a ** 2

    def level(self, y: np.ndarray) -> np.ndarray:
        """s(x) = sum (x_i / a_i)^2: < 1 inside the basin."""
        return (y * y) @ self.inv_a2

    def pack(self):
        return np.concatenate([[self.failure["divergence"]], self.inv_a2])

    def apply_kind(self, kind, y, values, dim_index):
        if kind == "initial_offset":
            y[:, self.offset_index[dim_index]] += values
        else:
            super().apply_kind(kind, y, values, dim_index)

    def exact_min_radius(self) -> float:
        """Closed-form R* in the experiment's normalised space for the current values."""
        r = np.inf
        for j, dim in enumerate(self.space.dimensions):
            i = self.offset_index.get(j)
            if i is None and dim.kind.startswith("offset:"):
                i = self.state_names.index(dim.kind[len("offset:"):])
            if i is None:
                continue
            for b in (dim.upper, -dim.lower):
                if b > 0:
                    r = min(r, self.a[i] / b)
        return float(r)
