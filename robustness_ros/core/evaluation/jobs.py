"""One evaluate call as the dispatcher sees it: its trials, what is dispatched, what is
decided (the stop rule), and what happens to trials whose worker died.

With ``stop_on_failure`` a job is decided by its lowest-index failure: nothing after it is
dispatched, and results after it are extra (kept apart, never counted), so the decided
prefix is the same whatever order the workers finish in.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..model.system import TrialResult

MAX_ATTEMPTS = 2  # a trial whose worker dies is run again once; a second death is "worker_died"


class Job:
    """The trials of one evaluate call (all access under the dispatcher's lock)."""

    def __init__(self, factory, disturbances: np.ndarray, parameters, record: bool, stop_on_failure: bool):
        self.factory = factory
        self.disturbances = disturbances
        self.parameters = dict(parameters or {})
        self.record = record
        self.stop_on_failure = stop_on_failure
        self.n = len(disturbances)
        self.state = (factory.key, tuple(sorted(self.parameters.items())))  # what a worker must hold
        self.next_index = 0           # first index never dispatched
        self.retry: deque[int] = deque()  # indices to dispatch again, one by one, first
        self.attempts: dict[int, int] = {}
        self.results: dict[int, TrialResult] = {}
        self.min_failure = self.n     # lowest failing index seen
        self.decided_count = 0        # length of the decided prefix
        self.stopped = False          # the prefix ends with a failure (stop_on_failure)
        self.executed = 0             # trials sent to workers, retries and discarded ones included
        self.running = 0              # tasks of this job on workers
        self.served = 0               # trials dispatched (fair scheduling)
        self.chunk: int | None = None  # a BatchSystem's chunk size, fixed at its first dispatch
        self.closed = False           # decided, cancelled or failed: nothing more is dispatched
        self.error: BaseException | None = None

    # -- dispatching --------------------------------------------------------

    def limit(self) -> int:
        """Indices below this may still matter."""
        return self.min_failure if self.stop_on_failure else self.n

    def has_work(self) -> bool:
        return not self.closed and (bool(self.retry) or self.next_index < self.limit())

    def next_chunk(self, size: int) -> range:
        """Up to ``size`` consecutive undispatched indices; a retried index goes alone."""
        if self.closed:
            return range(0)
        while self.retry:
            i = self.retry.popleft()
            if i < self.limit():
                return range(i, i + 1)
        first = self.next_index
        stop = max(first, min(self.limit(), first + max(1, size)))
        self.next_index = stop
        return range(first, stop)

    def unsent(self, indices: range) -> None:
        """``indices`` never reached a worker: dispatch them again (no attempt counted)."""
        self.retry.extendleft(reversed(indices))

    def lost(self, indices: range, reason: str = "worker_died", **failure) -> None:
        """Their worker died (or stopped answering): each is run again alone, in order, unless
        this was its last attempt, which fails with ``reason``."""
        for index in reversed(indices):
            self.attempts[index] = self.attempts.get(index, 0) + 1
            if self.attempts[index] >= MAX_ATTEMPTS:
                self.record_result(index, TrialResult.failure(reason, **failure))
            else:
                self.retry.appendleft(index)

    # -- results ------------------------------------------------------------

    def record_result(self, index: int, result: TrialResult) -> None:
        if self.closed or index in self.results:
            return
        self.results[index] = result
        if not result.recovered:
            self.min_failure = min(self.min_failure, index)
        while not self.stopped and self.decided_count in self.results:
            self.decided_count += 1
            if self.stop_on_failure and not self.results[self.decided_count - 1].recovered:
                self.stopped = True

    def fail(self, error: BaseException) -> None:
        """The caller raises ``error``; nothing more is dispatched."""
        if self.error is None:
            self.error = error
        self.closed = True

    def extra(self) -> dict[int, TrialResult]:
        """Results past the deciding failure (stop_on_failure), by index in order: trials
        that ran although they no longer count."""
        if not self.stopped:
            return {}
        return {i: self.results[i] for i in sorted(self.results) if i >= self.decided_count}

    def decided(self) -> bool:
        return self.error is not None or self.stopped or self.decided_count == self.n

    def missing(self) -> list[int]:
        """Indices of the undecided prefix without a result."""
        return [i for i in range(self.limit()) if i not in self.results]
