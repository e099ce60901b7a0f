"""A small driven mass-spring cloth: a limit cycle, hanging or held upside down by vibration.

``rows x cols`` nodes of mass ``node_mass`` on a square grid of ``spacing``; structural,
shear and bending springs (stiffness ``stiffness``, damping ``spring_damping`` along the
spring) and air drag ``drag`` on every node, gravity along -z. The top row (row 0) is
clamped to a bar driven along x and z, ``x_bar = drive_amplitude sin(w t)``, ``z_bar =
drive_vertical sin(w t)``, ``w = 2 pi / attractor.period``. Rows 1.. are free; their state is
positions then velocities, named ``x_r_c``/``y_r_c``/``z_r_c`` and ``vx_r_c``/``vy_r_c``/``vz_r_c``.

``start: down`` hangs the cloth below the bar; ``start: up`` stands it above (row r at z =
+r spacing). Upright, the cloth is a stack of inverted pendulums out of its plane (its springs
all lie in the plane, so nothing resists bending out of it): without drive it is an unstable
equilibrium that any push topples. A fast vertical drive makes it an attractor (Kapitza: the
drive's mean effect is a restoring force once roughly (a w)^2 > 2 g L); the shipped experiment
(config/cloth.yaml) is that one, and the attractor check refuses the undriven one.
Failures: a bottom-row node (the free edge) crossing the moving bar's height to the other
side, plus ``failure.flip_height`` (``flipped``: a hanging cloth swung over, an upright one
fallen), a spring stretched beyond ``failure.max_strain`` (``torn``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...model.experiment import ExperimentError
from ...model.options import Option
from .base import OdeSystem

# p = [cols, free nodes, springs, node mass, stiffness, spring damping, drag, gravity, drive amplitude x,
#      drive angular frequency, flip height, max strain, drive amplitude z, side] + bar x (cols) + spring
#      i, j (node indices, as floats) + rest lengths; nodes are numbered row by row, the first ``cols``
#      being the bar; side is +1 for a cloth hanging below the bar, -1 for one standing above it
HEAD = 14


@njit(inline="always")
def _position(y, p, node, axis, cols, bar_dx, bar_dz):
    """Coordinate ``axis`` of ``node``: a bar node is moved by ``(bar_dx, 0, bar_dz)``, a free one is in ``y``."""
    if node < cols:
        if axis == 0:
            return p[HEAD + node] + bar_dx
        return bar_dz if axis == 2 else 0.0
    return y[3 * (node - cols) + axis]


@njit
def cloth_rhs(t, y, p, out):
    """Positions' rates are the velocities; accelerations from spring tensions (stiffness and
    damping along each spring), air drag and gravity."""
    cols, free, springs = int(p[0]), int(p[1]), int(p[2])
    mass, stiffness, spring_damping, drag, gravity, w = p[3], p[4], p[5], p[6], p[7], p[9]
    sin, cos = np.sin(w * t), np.cos(w * t)
    bar_dx, bar_vx, bar_dz, bar_vz = p[8] * sin, p[8] * w * cos, p[12] * sin, p[12] * w * cos
    o_i, o_j, o_rest = HEAD + cols, HEAD + cols + springs, HEAD + cols + 2 * springs
    nf = 3 * free
    for k in range(nf):
        out[k] = y[nf + k]
        out[nf + k] = 0.0
    for s in range(springs):
        i, j = int(p[o_i + s]), int(p[o_j + s])
        bj = 3 * (j - cols)                    # j is always a free node (no bar-bar springs, i < j)
        d0 = y[bj] - _position(y, p, i, 0, cols, bar_dx, bar_dz)
        d1 = y[bj + 1] - _position(y, p, i, 1, cols, bar_dx, bar_dz)
        d2 = y[bj + 2] - _position(y, p, i, 2, cols, bar_dx, bar_dz)
        if i < cols:
            r0, r1, r2 = y[nf + bj] - bar_vx, y[nf + bj + 1], y[nf + bj + 2] - bar_vz
        else:
            bi = 3 * (i - cols)
            r0, r1, r2 = y[nf + bj] - y[nf + bi], y[nf + bj + 1] - y[nf + bi + 1], y[nf + bj + 2] - y[nf + bi + 2]
        length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / length, d1 / length, d2 / length
        tension = stiffness * (length - p[o_rest + s]) + spring_damping * (r0 * u0 + r1 * u1 + r2 * u2)
        if i >= cols:
            b = nf + 3 * (i - cols)
            out[b] += tension * u0
            out[b + 1] += tension * u1
            out[b + 2] += tension * u2
        out[nf + bj] -= tension * u0
        out[nf + bj + 1] -= tension * u1
        out[nf + bj + 2] -= tension * u2
    c = drag / mass
    for k in range(nf):
        out[nf + k] = out[nf + k] / mass - c * y[nf + k]
    for n in range(free):
        out[nf + 3 * n + 2] -= gravity


@njit
def cloth_predicates(t, y, p):
    """1 (flipped): a bottom-row node crossed the bar's height (plus the flip height) to the other
    side; 2 (torn): a spring strained too far."""
    cols, free, springs = int(p[0]), int(p[1]), int(p[2])
    sin = np.sin(p[9] * t)
    bar_dx, bar_dz, side = p[8] * sin, p[12] * sin, p[13]
    for n in range(free - cols, free):
        if side * (y[3 * n + 2] - bar_dz) > p[10]:
            return 1
    o_i, o_j, o_rest = HEAD + cols, HEAD + cols + springs, HEAD + cols + 2 * springs
    for s in range(springs):
        i, j = int(p[o_i + s]), int(p[o_j + s])
        acc = 0.0
        for a in range(3):
            d = _position(y, p, j, a, cols, bar_dx, bar_dz) - _position(y, p, i, a, cols, bar_dx, bar_dz)
            acc += d * d
        if abs(np.sqrt(acc) / p[o_rest + s] - 1.0) > p[11]:
            return 2
    return 0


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
        "drive_vertical": Option(0.0, nonneg=True, doc="bar motion amplitude along z (m): the Kapitza drive"),
        "start": Option("down", str, choices=("down", "up"),
                        doc="hanging below the bar (down) or standing above it (up): settling starts there"),
    }
    failure_spec = {
        "flip_height": Option(0.0, doc="a bottom-row node this far (m) past the moving bar's height, on the side "
                                       "opposite the start, has flipped over (hanging) or fallen (upright)"),
        "max_strain": Option(0.5, positive=True, doc="a spring stretched by more than this fraction is torn"),
    }
    kinds = {f"push_{a}": f"velocity (m/s) added to every free node along {a}" for a in "xyz"}
    rhs = staticmethod(cloth_rhs)
    predicates = staticmethod(cloth_predicates)
    reasons = ("flipped", "torn")

    def configure(self):
        rows, cols = self.settings["rows"], self.settings["cols"]
        if rows < 2:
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
        self.grid = grid

    def attractor_kind(self):
        return "limit_cycle"

    def pack(self):
        v, f = self.values, self.failure
        head = [self.cols, self.free, len(self.rest), v["node_mass"], v["stiffness"], v["spring_damping"], v["drag"],
                v["gravity"], v["drive_amplitude"], 2 * np.pi / self.experiment.attractor.period, f["flip_height"],
                f["max_strain"], v["drive_vertical"], -1.0 if v["start"] == "up" else 1.0]
        return np.concatenate([head, self.grid[: self.cols, 0], self.spring_i, self.spring_j, self.rest])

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
