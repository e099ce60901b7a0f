"""One evaluate call as the dispatcher sees it: its trials, what is dispatched, what is
decided (the stop rule), and what happens to trials whose worker died.

With ``stop_on_failure`` a job is decided by its lowest-index failure: nothing after it is
dispatched, and results after it are extra (kept apart, never counted), so the decided
prefix is the same whatever order the workers finish in.
"""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Mapping

import numpy as np

from ..model.system import TrialResult
from ..model.trial_batch import TrialBatch

MAX_ATTEMPTS = 2  # a trial whose worker dies is run again once; a second death is "worker_died"


class JobResults(Mapping):
    """A job's results by index: single records, and whole tasks' :class:`TrialBatch` chunks
    kept as arrays (a chunk's records are built only when read)."""

    def __init__(self):
        self.single: dict[int, TrialResult] = {}
        self.chunks: dict[int, TrialBatch] = {}   # first index -> chunk
        self._starts: list[int] = []               # the chunks' first indices, sorted

    def chunk_of(self, index: int) -> tuple[int, TrialBatch] | None:
        """``(first index, chunk)`` of the chunk holding ``index``, if any."""
        k = bisect.bisect_right(self._starts, index) - 1
        if k >= 0:
            start = self._starts[k]
            chunk = self.chunks[start]
            if index < start + len(chunk):
                return start, chunk
        return None

    def add_chunk(self, start: int, chunk: TrialBatch) -> None:
        bisect.insort(self._starts, start)
        self.chunks[start] = chunk

    def overlaps(self, indices: range) -> bool:
        """Some index of ``indices`` has a result already."""
        return (any(i in indices for i in self.single) or self.chunk_of(indices.start) is not None
                or any(s in indices for s in self._starts))

    def __contains__(self, index) -> bool:
        return index in self.single or self.chunk_of(index) is not None

    def __getitem__(self, index: int) -> TrialResult:
        if index in self.single:
            return self.single[index]
        found = self.chunk_of(index)
        if found is None:
            raise KeyError(index)
        return found[1][index - found[0]]

    def __iter__(self):
        """Indices with a result, in order."""
        ranges = [range(s, s + len(self.chunks[s])) for s in self._starts]
        return iter(sorted([*self.single, *(i for r in ranges for i in r)]))

    def __len__(self) -> int:
        return len(self.single) + sum(len(c) for c in self.chunks.values())

    def longest_wall(self) -> float:
        """The longest wall time of one trial so far (s)."""
        walls = [r.wall_duration or 0.0 for r in self.single.values()] + [c.wall for c in self.chunks.values()]
        return max(walls, default=0.0)

    def pieces(self, lo: int, hi: int) -> list[tuple[int, list | TrialBatch]]:
        """``(first index, results)`` pieces covering ``[lo, hi)`` (all present), in order:
        runs of single records as lists, parts of chunks as :class:`TrialBatch` slices."""
        out: list = []
        i = lo
        while i < hi:
            if i in self.single:
                if out and type(out[-1][1]) is list and out[-1][0] + len(out[-1][1]) == i:
                    out[-1][1].append(self.single[i])
                else:
                    out.append((i, [self.single[i]]))
                i += 1
                continue
            start, chunk = self.chunk_of(i)
            stop = min(hi, start + len(chunk))
            out.append((i, chunk[i - start:stop - start]))
            i = stop
        return out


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
        self.results = JobResults()
        self.min_failure = self.n     # lowest failing index seen
        self.decided_count = 0        # length of the decided prefix
        self.stopped = False          # the prefix ends with a failure (stop_on_failure)
        self.executed = 0             # trials sent to workers, retries and discarded ones included
        self.running = 0              # tasks of this job on workers
        self.served = 0               # trials dispatched (fair scheduling)
        self.chunk: int | None = None  # a BatchSystem's chunk size, fixed at its first dispatch
        self.local_size = 0           # trials of the caller's last run of this job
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
        self.results.single[index] = result
        if not result.recovered:
            self.min_failure = min(self.min_failure, index)
        self._advance()

    def record_results(self, indices: range, results) -> None:
        """A task's results: a :class:`TrialBatch` of the whole range is kept as one chunk."""
        if (isinstance(results, TrialBatch) and len(results) == len(indices) and len(indices) > 1 and not self.closed
                and not self.results.overlaps(indices)):
            self.results.add_chunk(indices.start, results)
            failed = np.flatnonzero(~results.recovered)
            if failed.size:
                self.min_failure = min(self.min_failure, indices.start + int(failed[0]))
            self._advance()
            return
        for index, result in zip(indices, results, strict=False):
            self.record_result(index, result)

    def _advance(self) -> None:
        """Extend the decided prefix over the results that arrived (the stop rule)."""
        while not self.stopped:
            k = self.decided_count
            single = self.results.single.get(k)
            if single is not None:
                self.decided_count += 1
                if self.stop_on_failure and not single.recovered:
                    self.stopped = True
                continue
            chunk = self.results.chunks.get(k)
            if chunk is None:
                return
            failed = np.flatnonzero(~chunk.recovered) if self.stop_on_failure else ()
            if len(failed):
                self.decided_count = k + int(failed[0]) + 1
                self.stopped = True
                return
            self.decided_count = k + len(chunk)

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
        return {i: self.results[i] for i in self.results if i >= self.decided_count}

    def decided(self) -> bool:
        return self.error is not None or self.stopped or self.decided_count == self.n

    def missing(self) -> list[int]:
        """Indices of the undecided prefix without a result."""
        return [i for i in range(self.limit()) if i not in self.results]
