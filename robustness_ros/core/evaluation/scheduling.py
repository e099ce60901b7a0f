"""Which trials an idle worker runs next: fair to concurrent callers, sticky to the system
and parameters a worker already holds, and vectorised for BatchSystems.

- Fairness: the job served least so far goes first (ties rotate), each job's trials in
  order, so a small job arriving behind a big one gets workers at once and no caller starves.
- Affinity: a job whose system and parameters the worker already holds may go first while
  it is fewer than ``AFFINITY * workers`` trials ahead of the least-served job, so workers
  do not re-apply parameters (and re-settle) on every trial of interleaved goals.
- Chunks: a BatchSystem's trials go in chunks (one share of the job per worker, run with
  ``run_batch``); other systems' one at a time. Whether a factory's system is a BatchSystem
  is learnt from the first result a worker returns (or told by a backend that knows).
"""

from __future__ import annotations

import itertools
from collections.abc import Hashable

from .jobs import Job

AFFINITY = 4


class Scheduler:
    """The dispatch policy (all access under the dispatcher's lock)."""

    def __init__(self, workers: int):
        self.workers = workers
        self._turn = itertools.count()  # rotates ties between equally served jobs
        self._batch: dict = {}          # factory key -> its system runs vectorised batches

    def learn(self, key: Hashable, batch: bool) -> None:
        self._batch[key] = batch

    def is_batch(self, key: Hashable) -> bool | None:
        """Whether the system of ``key`` runs vectorised batches (``None``: not known yet)."""
        return self._batch.get(key)

    def chunk_size(self, job: Job) -> int:
        if self._batch.get(job.factory.key):
            return -(-(job.limit() - job.next_index) // self.workers)
        return 1

    def next_task(self, jobs: list[Job], holds: tuple | None) -> tuple[Job, range] | None:
        """The job and indices an idle worker runs next; ``holds`` is the (key, parameters)
        state of its last task."""
        jobs = [j for j in jobs if j.has_work()]
        if len(jobs) == 1:  # the common case: nothing to arbitrate
            return self._take(jobs[0])
        if not jobs:
            return None
        start = next(self._turn) % len(jobs)
        jobs = sorted(jobs[start:] + jobs[:start], key=lambda j: j.served)  # stable: ties rotate
        if holds is not None:
            near = [j for j in jobs if j.served < jobs[0].served + AFFINITY * self.workers and j.state == holds]
            jobs = near + [j for j in jobs if j not in near]
        for job in jobs:
            if picked := self._take(job):
                return picked
        return None

    def _take(self, job: Job) -> tuple[Job, range] | None:
        indices = job.next_chunk(self.chunk_size(job))
        if not indices:
            return None
        job.served += len(indices)
        return job, indices
