"""A small driven mass-spring cloth: a limit cycle with a wrong (inverted) twin.

``rows x cols`` nodes of mass ``node_mass`` on a square grid of ``spacing``; structural,
shear and bending springs (stiffness ``stiffness``, damping ``spring_damping`` along the
spring) and air drag ``drag`` on every node, gravity along -z. The top row (row 0) is
clamped to a bar driven horizontally, ``x_bar = drive_amplitude sin(2 pi t / T)`` with
``T = attractor.period``. Rows 1.. are free; their state is positions then velocities,
named ``x_r_c``/``y_r_c``/``z_r_c`` and ``vx_r_c``/``vy_r_c``/``vz_r_c``.

Hanging down is the intended attractor. A stiff cloth started upright (``start: up``)
stays up as an in-plane cantilever and settles onto an upright cycle: the settling check
(``attractor.expected``) flags it. Failures: a bottom-row node above the bar
(``flipped``), a spring stretched beyond ``failure.max_strain`` (``torn``).
"""

from __future__ import annotations

import numpy as np

from ...dynamics.recovery import FailurePredicate
from ...model.options import Option
from .base import OdeSystem


class Cloth(OdeSystem):
    type_name = "cloth"
    settings_spec = {
        "rows": Option(4, int, positive=True, doc="node rows (row 0 is the driven bar)"),
        "cols": Option(4, int, positive=True, doc="node columns"),
        "spacing": Option(0.1, positive=True, doc="rest distance between neighbours (m)"),
        "node_mass": Option(0.01, positive=True, doc="mass of each node (kg)"),
        "stiffness": Option(100.0, positive=True, doc="spring stiffness (N/m)"),
        "spring_damping": Option(0.05, nonneg=True, doc="damping along each spring (N s/m)"),
        "drag": Option(0.02, nonneg=True, doc="air drag per node (N s/m)"),
        "gravity": Option(9.81, nonneg=True, doc="gravity (m/s^2), along -z"),
        "drive_amplitude": Option(0.02, nonneg=True, doc="bar motion amplitude along x (m)"),
        "start": Option("down", str, choices=("down", "up"), doc="configuration the settling starts from"),
    }
    failure_spec = {
        "flip_height": Option(0.0, doc="a bottom-row node above this z (m, bar at 0) has flipped over"),
        "max_strain": Option(0.5, positive=True, doc="a spring stretched by more than this fraction is torn"),
    }
    kinds = {f"push_{a}": f"velocity (m/s) added to every free node along {a}" for a in "xyz"}

    def configure(self):
        rows, cols = self.settings["rows"], self.settings["cols"]
        if rows < 2:
            from ...model.experiment import ExperimentError
            raise ExperimentError(f"system.settings.rows: needs >= 2 (a bar and a free row), got {rows}")
        self.rows, self.cols = rows, cols
        self.free = (rows - 1) * cols
        nodes = [(r, c) for r in range(1, rows) for c in range(cols)]
        self.position_names = [f"{a}_{r}_{c}" for r, c in nodes for a in "xyz"]
        self.velocity_names = [f"v{a}_{r}_{c}" for r, c in nodes for a in "xyz"]
        self.state_names = self.position_names + self.velocity_names
        h = self.settings["spacing"]
        grid = np.array([[c * h, 0.0, -r * h] for r in range(rows) for c in range(cols)])
        index = {(r, c): r * cols + c for r in range(rows) for c in range(cols)}
        pairs = []
        for r in range(rows):
            for c in range(cols):
                for dr, dc in ((0, 1), (1, 0), (1, 1), (0, 2), (2, 0)):
                    if (r + dr, c + dc) in index and not (r == 0 and r + dr == 0):
                        pairs.append((index[r, c], index[r + dr, c + dc]))
                if (r + 1, c - 1) in index:
                    pairs.append((index[r, c], index[r + 1, c - 1]))
        self.spring_i = np.array([p[0] for p in pairs])
        self.spring_j = np.array([p[1] for p in pairs])
        self.rest = np.linalg.norm(grid[self.spring_j] - grid[self.spring_i], axis=1)
        incidence = np.zeros((len(pairs), rows * cols))        # force on nodes = incidence.T @ spring forces
        incidence[np.arange(len(pairs)), self.spring_i] = 1.0
        incidence[np.arange(len(pairs)), self.spring_j] = -1.0
        self.incidence_free = incidence[:, cols:].T.copy()     # (free, springs)
        self.grid = grid

    def attractor_kind(self):
        return "limit_cycle"

    def apply_values(self):
        self.omega_drive = 2 * np.pi / self.experiment.attractor.period
        self.bar_x = self.grid[: self.cols, 0]

    def bar(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities of the driven top row at time t: ``(cols, 3)`` each."""
        a = self.values["drive_amplitude"]
        pos = np.zeros((self.cols, 3))
        vel = np.zeros((self.cols, 3))
        pos[:, 0] = self.bar_x + a * np.sin(self.omega_drive * t)
        vel[:, 0] = a * self.omega_drive * np.cos(self.omega_drive * t)
        return pos, vel

    def _nodes(self, t, y):
        n, f = y.shape[0], self.free
        bar_p, bar_v = self.bar(t)
        p = np.concatenate([np.broadcast_to(bar_p, (n, self.cols, 3)), y[:, : 3 * f].reshape(n, f, 3)], axis=1)
        v = np.concatenate([np.broadcast_to(bar_v, (n, self.cols, 3)), y[:, 3 * f:].reshape(n, f, 3)], axis=1)
        return p, v

    def rhs(self, t, y):
        v_vals = self.values
        p, v = self._nodes(t, y)
        d = p[:, self.spring_j] - p[:, self.spring_i]                   # (n, S, 3)
        length = np.sqrt(np.einsum("nsk,nsk->ns", d, d))
        u = d / length[..., None]
        rel = np.einsum("nsk,nsk->ns", v[:, self.spring_j] - v[:, self.spring_i], u)
        tension = v_vals["stiffness"] * (length - self.rest) + v_vals["spring_damping"] * rel
        n = y.shape[0]
        spring_force = (tension[..., None] * u).transpose(1, 0, 2).reshape(len(self.rest), 3 * n)
        force = (self.incidence_free @ spring_force).reshape(self.free, n, 3).transpose(1, 0, 2)  # one BLAS call
        vel = v[:, self.cols:]
        acc = force / v_vals["node_mass"] - (v_vals["drag"] / v_vals["node_mass"]) * vel
        acc[..., 2] -= v_vals["gravity"]
        return np.concatenate([vel.reshape(y.shape[0], -1), acc.reshape(y.shape[0], -1)], axis=1)

    def initial_state(self):
        free = self.grid[self.cols:].copy()
        if self.values["start"] == "up":
            free[:, 2] *= -1.0
        return np.concatenate([free.ravel(), np.zeros(3 * self.free)])

    def apply_kind(self, kind, y, values, dim_index):
        if kind.startswith("push_"):
            axis = "xyz".index(kind[-1])
            y[:, 3 * self.free + axis::3] += values[:, None]
        else:
            super().apply_kind(kind, y, values, dim_index)

    def spring_strain(self, t, y) -> np.ndarray:
        """Largest relative stretch over all springs, ``(n,)``."""
        p, _ = self._nodes(t, y)
        length = np.linalg.norm(p[:, self.spring_j] - p[:, self.spring_i], axis=2)
        return np.max(np.abs(length / self.rest - 1.0), axis=1)

    def predicates(self):
        f, cols = self.free, self.cols
        bottom_z = np.arange(3 * (f - cols) + 2, 3 * f, 3)
        height, strain = self.failure["flip_height"], self.failure["max_strain"]
        return [FailurePredicate("flipped", lambda t, y: np.max(y[:, bottom_z], axis=1) > height),
                FailurePredicate("torn", lambda t, y: self.spring_strain(t, y) > strain)]
