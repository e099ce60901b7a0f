"""What tasks cost, measured while a pool runs, and the rule that decides from it whether the
caller runs a job's trials itself instead of sending them to workers.

A task sent to a worker costs its trials plus ``overhead``: pickling, two pipe messages and
waking the dispatcher and the caller (measured here: 0.44 ms median; :data:`OVERHEAD` is the
start value until the pool has measured its own). A system's batch of ``n`` trials costs
``a + b n`` (a least-squares fit of the recent tasks' sizes and wall times; ``a`` is what a
vectorised batch pays per step whatever its size, 0 for one-by-one systems). Splitting ``n``
trials over ``k`` workers saves at most ``b n (1 - 1/k)`` (``k``: the workers, or the job's
tasks if fewer and no other job waits), so the caller keeps a job when

- the saving is below ``LOCAL_FACTOR`` overheads (it could not pay for the round trips, with
  the second core shared), or below ``SPLIT_GAIN`` of the job's cost (a small promised saving
  turns into a loss when another process takes the second core: measured, cloth's 16-point
  spheres, ~30 % promised, ran 0.78x), or
- it *cannot be split*: one task left and no other job waiting for workers (a minRad ray's one
  point), where a worker would only add the overhead, or
- it is *not measured yet*: a system's first trial runs in the caller to measure the cost, and
  a BatchSystem measured at one batch size only runs a ``PROBE``-trial prefix of a larger job
  there too, so ``a`` and ``b`` are told apart before a grid is split (one compiled trial's
  wall time is mostly the call's, not the trial's).

A split is also charged what sending the results back costs, per trial, measured by
``bench/bench_transfer.py`` (an 80,000-trial pendulum task through a pipe, pickled in the
worker, unpickled and recorded in the caller): ``TRANSFER`` for results as records (3.8 us
in the worker and 13.6 us in the caller at load 5; 4-5 us each on an idle machine),
``TRANSFER_ARRAY`` for a :class:`~..model.trial_batch.TrialBatch` (0.09 and 0.08 us), which is
how compiled batches come back (learnt per system from the results it returned); and, while a
local pool's workers do not exist yet, ``START`` for forking them.

A system whose trial ever killed its worker never runs in the caller again.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable

import numpy as np

from ..model.trial_batch import TrialBatch, total_wall

OVERHEAD = 0.5e-3    # s, per remote task before one is measured
LOCAL_FACTOR = 4.0   # a split must save more than this many overheads
SPLIT_GAIN = 0.4     # ... and this fraction of the job's cost (two workers save 0.5 at most)
ALPHA = 0.3          # weight of a new measurement of the overhead
PROBE = 64           # trials of a BatchSystem's prefix the caller runs to measure a second batch size
TRANSFER = 5e-6      # s, sending one trial's result back from a worker, as a record
TRANSFER_ARRAY = 1e-7  # s, the same in a TrialBatch (arrays; bench/bench_transfer.py)
START = 0.01         # s, forking a local pool's workers, before they exist
HISTORY = 32         # recent (size, wall time) tasks a system's cost is fitted to


class Costs:
    """Measured costs and the local-or-remote rule (all access under the dispatcher's lock)."""

    def __init__(self, overhead: float = OVERHEAD):
        self.overhead = overhead
        self._tasks: dict[Hashable, deque] = {}
        self._fit: dict[Hashable, tuple[float, float]] = {}
        self._unsafe: set[Hashable] = set()
        self._arrays: set[Hashable] = set()   # keys whose batches come back as TrialBatch arrays

    def batch(self, key: Hashable) -> tuple[float, float] | None:
        """``(a, b)``: a task of ``n`` trials of ``key`` costs ``a + b n`` s (``None``: never measured)."""
        return self._fit.get(key)

    def sizes(self, key: Hashable) -> set[int]:
        """The task sizes ``key``'s recent costs were measured at."""
        return {n for n, _ in self._tasks.get(key, ())}

    def trial(self, key: Hashable) -> float | None:
        """Estimated seconds of one trial of ``key`` on its own."""
        fit = self._fit.get(key)
        return None if fit is None else fit[0] + fit[1]

    def observe(self, key: Hashable, results, elapsed: float | None = None) -> None:
        """Learn from a task's results; ``elapsed`` (s, sent to done) for a remote task."""
        if not results:
            return
        walls = total_wall(results)
        if isinstance(results, TrialBatch):
            self._arrays.add(key)
        tasks = self._tasks.setdefault(key, deque(maxlen=HISTORY))
        tasks.append((len(results), walls))
        self._fit[key] = _fit(tasks)
        if elapsed is not None:
            self.overhead = (1.0 - ALPHA) * self.overhead + ALPHA * max(0.0, elapsed - walls)

    def mark_unsafe(self, key: Hashable) -> None:
        """A trial of ``key`` killed its worker: it would kill the caller."""
        self._unsafe.add(key)

    def local(self, key: Hashable, trials: int, tasks: int, others: bool, batch: bool, workers: int,
              started: bool = True) -> bool:
        """Whether the caller should run ``trials`` remaining trials (``tasks`` tasks for
        ``workers`` workers) of ``key`` (``batch``: a BatchSystem) itself; ``others``: other
        jobs wait for workers; ``started``: the workers exist."""
        if key in self._unsafe:
            return False
        if tasks <= 1 and not others:
            return True
        fit = self._fit.get(key)
        if fit is None or (batch and trials > PROBE and len(self.sizes(key)) < 2):
            return True  # measure it here (its first trial; a BatchSystem's second batch size)
        a, b = fit
        k = workers if others else max(1, min(workers, tasks))  # others keep the other workers busy
        transfer = TRANSFER_ARRAY if key in self._arrays else TRANSFER
        saving = b * trials * (1.0 - 1.0 / k) - transfer * trials - (0.0 if started else START)
        return saving < max(LOCAL_FACTOR * self.overhead, SPLIT_GAIN * (a + b * trials))


def _fit(tasks) -> tuple[float, float]:
    """Least-squares ``(a, b)`` of ``wall = a + b n`` over ``(n, wall)`` tasks, both >= 0;
    through the origin while every task had the same size."""
    n = np.array([t[0] for t in tasks], dtype=float)
    wall = np.array([t[1] for t in tasks], dtype=float)
    if np.ptp(n) == 0:
        return 0.0, float(wall.sum() / n.sum())
    b, a = np.polyfit(n, wall, 1)
    if b < 0:
        return float(wall.mean()), 0.0
    if a < 0:
        return 0.0, float(wall.sum() / n.sum())
    return float(a), float(b)
