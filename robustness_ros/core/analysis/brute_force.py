"""Brute-force verification: a grid over a 2-D disturbance space, every node simulated.

The recover/fail map is the ground truth minRad is checked against: the closest failing node bounds R* from above, up to the grid spacing.
Nodes are spaced evenly in normalised coordinates (``[-1, 1]`` per two-sided dimension,
``[0, 1]`` per one-sided one), so the map is drawn in physical units without distortion of
what minRad sees.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..model.spaces import DisturbanceSpace, SpaceError
from ..model.system import TrialResult
from ..model.trial_batch import outcomes, reasons


@dataclass
class GridMap:
    """Outcome of every node: ``recovered[i, j]`` is the node ``(u0[i], u1[j])``."""

    space: DisturbanceSpace
    normalized_axes: tuple[np.ndarray, np.ndarray]
    recovered: np.ndarray
    reasons: list[list[str]]
    simulations: int

    @property
    def physical_axes(self) -> tuple[np.ndarray, np.ndarray]:
        u0, u1 = self.normalized_axes
        pts0 = self.space.to_physical(np.column_stack([u0, np.zeros_like(u0)]))[:, 0]
        pts1 = self.space.to_physical(np.column_stack([np.zeros_like(u1), u1]))[:, 1]
        return pts0, pts1

    def node_norms(self) -> np.ndarray:
        u0, u1 = np.meshgrid(*self.normalized_axes, indexing="ij")
        return np.hypot(u0, u1)

    @property
    def closest_failure_norm(self) -> float | None:
        """Normalised norm of the closest failing node (an upper bound of R*), or None."""
        failed = ~self.recovered
        return float(self.node_norms()[failed].min()) if failed.any() else None

    def to_dict(self) -> dict:
        s0, s1 = self.physical_axes
        return {
            "dimension_names": self.space.names,
            "normalized_axes": [a.tolist() for a in self.normalized_axes],
            "physical_axes": [s0.tolist(), s1.tolist()],
            "recovered": self.recovered.tolist(),
            "closest_failure_norm": self.closest_failure_norm,
            "simulations": self.simulations,
        }


def grid_axes(space: DisturbanceSpace, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised node coordinates per dimension of a 2-D space."""
    if space.dim != 2:
        raise SpaceError(f"a grid needs a 2-D disturbance space, this one has {space.dim} dimensions "
                         f"({', '.join(space.names)})")
    if isinstance(resolution, bool) or not isinstance(resolution, int) or resolution < 2:
        raise SpaceError(f"grid resolution must be an integer >= 2, got {resolution!r}")
    return tuple(np.linspace(0.0 if d.one_sided else -1.0, 1.0, resolution) for d in space.dimensions)


def grid_map(evaluate: Callable, space: DisturbanceSpace, resolution: int,
             on_result: Callable[[int, TrialResult], None] | None = None,
             should_stop: Callable[[], bool] | None = None,
             on_progress: Callable[[int], None] | None = None) -> GridMap:
    """Simulate every node. ``evaluate(physical (n, d), on_result=, should_stop=,
    stop_on_failure=False[, on_results=]) -> Evaluation`` (a partial
    :meth:`EvaluationPool.evaluate`). ``on_progress(k)`` is told each time ``k`` more nodes
    are decided: unlike ``on_result`` it needs no per-node record (a compiled grid's outcomes
    stay arrays from the kernel to the map)."""
    u0, u1 = grid_axes(space, resolution)
    nodes = np.stack(np.meshgrid(u0, u1, indexing="ij"), axis=-1).reshape(-1, 2)
    options = {} if on_progress is None else {"on_results": lambda first, results: on_progress(len(results))}
    ev = evaluate(space.to_physical(nodes), on_result=on_result, should_stop=should_stop, stop_on_failure=False,
                  **options)
    if ev.cancelled or len(ev.results) < len(nodes):
        raise InterruptedError("grid evaluation was cancelled")
    recovered = outcomes(ev.results).reshape(len(u0), len(u1))
    words = reasons(ev.results)
    rows = [words[i * len(u1):(i + 1) * len(u1)] for i in range(len(u0))]
    return GridMap(space, (u0, u1), recovered, rows, ev.executed)
