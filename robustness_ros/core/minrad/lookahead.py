"""Simulating ahead of need: points a run will probably ask for next, run on workers that
would otherwise wait, kept until asked for.

A ray bisects its boundary one point per batch, so a pool of several workers runs one trial
while the others idle. A ray knows the point it will test after each outcome of the current
one, so a batch may carry those *ahead* points on idle workers; when the run asks for a point
already simulated, its result comes from here without a round to the pool. Trials are
deterministic (the same disturbance gives the same trial), so the run, its records and its
counts are exactly those without looking ahead; only ``simulations_total`` (every trial
started) grows by the ahead points never asked for.

It pays only when a trial costs far more than a worker's round trip (pybullet, ~50-300 ms a
trial, against ~0.5 ms): below :data:`AHEAD_ABOVE` a second worker's trial saves less than
it costs, so nothing is run ahead.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..model.system import TrialResult

AHEAD_ABOVE = 5e-3  # s, mean trial wall time below which no point is run ahead
ALPHA = 0.3         # weight of a new batch in the mean trial wall time


class Lookahead:
    """Results of points run ahead, by exact (folded, normalised) point."""

    def __init__(self, idle_workers: Callable[[], int] | None = None):
        self.idle_workers = idle_workers
        self.trial_cost = 0.0  # s, a running mean of trial wall times
        self._kept: dict[bytes, TrialResult] = {}

    def room(self, batch: int) -> int:
        """How many ahead points a batch of ``batch`` points may carry now."""
        if self.idle_workers is None or self.trial_cost < AHEAD_ABOVE:
            return 0
        return max(0, self.idle_workers() - batch)

    def measure(self, results: list[TrialResult]) -> None:
        """Update the running mean of trial wall times with a batch's results."""
        if results:
            mean = sum(r.wall_duration or 0.0 for r in results) / len(results)
            self.trial_cost = mean if not self.trial_cost else (1 - ALPHA) * self.trial_cost + ALPHA * mean

    def keep(self, points: np.ndarray, results: list[TrialResult]) -> None:
        for p, r in zip(points, results, strict=False):
            self._kept[p.tobytes()] = r

    def drain(self) -> list[tuple[np.ndarray, TrialResult]]:
        """Every kept (point, result) never asked for, in the order they ran (then forgotten)."""
        kept, self._kept = self._kept, {}
        return [(np.frombuffer(k, dtype=float).copy(), r) for k, r in kept.items()]

    def take(self, points: np.ndarray) -> list[TrialResult] | None:
        """The kept results of every one of ``points`` (then forgotten), or ``None`` if any is missing."""
        keys = [p.tobytes() for p in points]
        if not keys or any(k not in self._kept for k in keys):
            return None
        return [self._kept.pop(k) for k in keys]
