"""What tasks cost, measured while a pool runs, and the rule that decides from it whether the
caller runs a job's trials itself instead of sending them to workers.

A task sent to a worker costs its trials plus ``overhead``: pickling, two pipe messages and
waking the dispatcher and the caller (measured here: 0.3-0.5 ms; :data:`OVERHEAD` is the
start value until the pool has measured its own). Splitting trials that cost ``C`` in all over
``k`` workers saves at most ``C (1 - 1/k)``, so the caller keeps a job that

- is *cheap*: its remaining trials are estimated below ``LOCAL_FACTOR * overhead`` (the split
  could not save one overhead; the factor covers the second core being shared), or
- *cannot be split*: one task left and no other job waiting for workers (a minRad ray's one
  point), where a worker would only add the overhead, or
- is *not measured yet* and not a BatchSystem: its first trial runs in the caller to measure
  the cost (a BatchSystem's batch cost is not its trials' sum: its first job goes to workers).

A trial's cost is an average (EWMA) of what results report as ``wall_duration`` (a batch's
trials report the batch's wall time over its size). A system whose trial ever killed its
worker never runs in the caller again.
"""

from __future__ import annotations

from collections.abc import Hashable

OVERHEAD = 0.5e-3    # s, per remote task before one is measured
LOCAL_FACTOR = 4.0   # a job estimated below this many overheads stays in the caller
ALPHA = 0.3          # weight of a new measurement in the averages


def _average(old: float | None, new: float) -> float:
    return new if old is None else (1.0 - ALPHA) * old + ALPHA * new


class Costs:
    """Measured costs and the local-or-remote rule (all access under the dispatcher's lock)."""

    def __init__(self, overhead: float = OVERHEAD):
        self.overhead = overhead
        self._trial: dict[Hashable, float] = {}
        self._unsafe: set[Hashable] = set()

    def trial(self, key: Hashable) -> float | None:
        """Estimated seconds per trial of the system of ``key`` (``None``: never measured)."""
        return self._trial.get(key)

    def observe(self, key: Hashable, results, elapsed: float | None = None) -> None:
        """Learn from a task's results; ``elapsed`` (s, sent to done) for a remote task."""
        if not results:
            return
        walls = sum(r.wall_duration or 0.0 for r in results)
        self._trial[key] = _average(self._trial.get(key), walls / len(results))
        if elapsed is not None:
            self.overhead = _average(self.overhead, max(0.0, elapsed - walls))

    def mark_unsafe(self, key: Hashable) -> None:
        """A trial of ``key`` killed its worker: it would kill the caller."""
        self._unsafe.add(key)

    def local(self, key: Hashable, trials: int, tasks: int, others: bool, batch: bool) -> bool:
        """Whether the caller should run ``trials`` remaining trials (``tasks`` tasks for the
        workers) of ``key`` (``batch``: a BatchSystem) itself; ``others``: other jobs wait for
        workers."""
        if key in self._unsafe:
            return False
        if tasks <= 1 and not others:
            return True
        cost = self._trial.get(key)
        if cost is None:
            return not batch
        return cost * trials < LOCAL_FACTOR * self.overhead
