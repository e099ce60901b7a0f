"""Recovery evaluation of a batch of trials integrated together.

Each trial ends as soon as its outcome is decided: it *recovers* once it has
converged to the attractor (phase-aligned for a limit cycle) and stayed within ``eps`` for
the verification window; it *fails* early when a task predicate fires (non-finite state,
divergence, a fall ...) or when it stays far from the attractor for too long; it fails with
``"timeout"`` when the horizon runs out. Decided trials are masked out, so a batch only
keeps integrating the undecided ones.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .attractors import Attractor, ConvergenceMonitor


@dataclass(frozen=True)
class FailurePredicate:
    """A task-level failure test: ``test(t, state)`` with ``state`` ``(n, s)`` (full states of
    ``n`` trials at simulated time ``t``) returns bool ``(n,)``, True where the trial failed;
    ``reason`` is the machine-readable word reported for it."""

    reason: str
    test: Callable[[float, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Outcome:
    """One decided trial: recovered or not, why not, after how many steps."""

    recovered: bool
    reason: str
    steps: int
    sim_duration: float
    distance: float            # last distance to the attractor over the tracked coordinates
    converged_step: int        # step that completed the verification window, -1 when never


class RecoveryEvaluator:
    """Outcome bookkeeping for ``batch`` trials stepped together from the attractor's phase 0.

    Feed every step's states with :meth:`update`; it returns which of the given rows are still
    running. ``far`` = ``(distance, steps)`` fails a trial that stayed farther than
    ``distance`` from the attractor for ``steps`` consecutive steps (``"far_from_attractor"``).
    """

    def __init__(self, attractor: Attractor, eps: float, window_steps: int, dt: float, max_steps: int,
                 batch: int, predicates: Sequence[FailurePredicate] = (), far: tuple[float, int] | None = None,
                 t0: float = 0.0):
        self.monitor = ConvergenceMonitor(attractor, eps, window_steps, batch)
        self.dt = float(dt)
        self.t0 = float(t0)
        self.max_steps = int(max_steps)
        self.batch = int(batch)
        self.predicates = tuple(predicates)
        self.far = far
        self.far_count = np.zeros(batch, dtype=np.int64)
        self.decided = np.zeros(batch, dtype=bool)
        self.recovered = np.zeros(batch, dtype=bool)
        self.decided_step = np.full(batch, -1, dtype=np.int64)
        self.reasons = [""] * batch

    @property
    def running(self) -> np.ndarray:
        """Indices of the trials not decided yet."""
        return np.flatnonzero(~self.decided)

    def _fail(self, rows: np.ndarray, reason: str, step: int) -> None:
        for r in rows[~self.decided[rows]]:
            self.reasons[r] = reason
        self.decided_step[rows[~self.decided[rows]]] = step
        self.decided[rows] = True

    def update(self, step: int, state: np.ndarray, tracked: np.ndarray, index: np.ndarray | None = None) -> np.ndarray:
        """Record step ``step`` (states after ``step`` integration steps since the disturbance):
        ``state`` ``(r, s)`` full states for the predicates, ``tracked`` ``(r, k)`` the attractor's
        coordinates, for rows ``index`` (default: all). Failure beats convergence at the same
        step. Returns bool ``(r,)``: still running."""
        rows = np.arange(self.batch) if index is None else np.asarray(index, dtype=np.int64)
        state = np.asarray(state, dtype=float)
        t = self.t0 + step * self.dt
        bad = ~np.all(np.isfinite(state), axis=1)
        self._fail(rows[bad], "nan", step)
        for pred in self.predicates:
            with np.errstate(invalid="ignore", over="ignore"):
                hit = np.asarray(pred.test(t, state), dtype=bool) & ~bad
            self._fail(rows[hit & ~self.decided[rows]], pred.reason, step)
        live = ~self.decided[rows]
        if np.any(live):
            converged = self.monitor.update(step, tracked[live], index=rows[live])[rows[live]]
            done = rows[live][converged]
            self.recovered[done] = True
            self.decided[done] = True
            self.decided_step[done] = step
            if self.far is not None:
                live_rows = rows[~self.decided[rows]]
                far = self.monitor.last_distance[live_rows] > self.far[0]
                self.far_count[live_rows] = np.where(far, self.far_count[live_rows] + 1, 0)
                self._fail(live_rows[self.far_count[live_rows] >= self.far[1]], "far_from_attractor", step)
        if step >= self.max_steps:
            self._fail(rows[~self.decided[rows]], "timeout", step)
        return ~self.decided[rows]

    def outcomes(self) -> list[Outcome]:
        """One :class:`Outcome` per trial (undecided ones count as ``"timeout"`` now)."""
        self._fail(self.running, "timeout", self.max_steps)
        return [Outcome(recovered=bool(self.recovered[i]), reason=self.reasons[i], steps=int(self.decided_step[i]),
                        sim_duration=float(self.decided_step[i] * self.dt),
                        distance=float(self.monitor.last_distance[i]),
                        converged_step=int(self.monitor.converged_step[i]))
                for i in range(self.batch)]


def simulate_until_decided(advance: Callable[[int, np.ndarray], np.ndarray], y0: np.ndarray,
                           evaluator: RecoveryEvaluator, track: Callable[[np.ndarray], np.ndarray],
                           record: bool = False) -> np.ndarray | None:
    """Integrate a batch until every trial is decided, dropping decided trials from the batch.

    ``advance(step, y)`` maps the states of the running trials at ``step`` to ``step + 1``;
    ``track(y)`` picks the attractor's coordinates. With ``record``, returns the states
    ``(max_steps + 1, n, s)`` (NaN after a trial was decided)."""
    y = np.array(y0, dtype=float)
    n = y.shape[0]
    history = np.full((evaluator.max_steps + 1, n, y.shape[1]), np.nan) if record else None
    rows = np.arange(n)
    step = 0
    while True:
        if history is not None:
            history[step, rows] = y
        keep = evaluator.update(step, y, track(y), index=rows)
        if not np.all(keep):
            rows, y = rows[keep], y[keep]
        if rows.size == 0 or step >= evaluator.max_steps:
            break
        y = advance(step, y)
        step += 1
    return history
