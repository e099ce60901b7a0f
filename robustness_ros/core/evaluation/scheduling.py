"""Which trials an idle worker runs next: fair to concurrent callers, sticky to the system
and parameters a worker already holds, and vectorised for BatchSystems.

- Fairness: the job served least so far goes first (ties rotate), each job's trials in
  order, so a small job arriving behind a big one gets workers at once and no caller starves.
- Affinity: a job whose system and parameters the worker already holds may go first while
  it is fewer than ``AFFINITY * workers`` trials ahead of the least-served job, so workers
  do not re-apply parameters (and re-settle) on every trial of interleaved goals.
- Chunks: a BatchSystem's trials go in chunks of one share of the job per worker, fixed when
  the job is first dispatched (each chunk runs until its slowest trial is decided, so smaller
  chunks at the end only add rounds); other systems' trials go one at a time. Whether a
  factory's system is a BatchSystem is learnt from the first result a worker returns (or told
  by a pool that built the system itself).
- The caller (pools that allow it): a job the measured costs say is cheaper in the calling
  thread (:mod:`.costs`) is not given to workers; the caller takes it with :meth:`take_local`,
  a large BatchSystem job in growing pieces, so the rule is asked again as the cost is learnt.
"""

from __future__ import annotations

import itertools
from collections.abc import Hashable

from .costs import PROBE, Costs
from .jobs import Job

AFFINITY = 4
GROWTH = 2      # a BatchSystem's next run in the caller is this many times its last one


class Scheduler:
    """The dispatch policy (all access under the dispatcher's lock)."""

    def __init__(self, workers: int, local: bool = False):
        self.workers = workers
        self.local = local              # the caller may run trials itself
        self.costs = Costs()
        self.workers_started = not local  # a local pool forks its workers when a job first needs them
        self._turn = itertools.count()  # rotates ties between equally served jobs
        self._batch: dict = {}          # factory key -> its system runs vectorised batches

    def learn(self, key: Hashable, batch: bool) -> None:
        self._batch[key] = batch

    def is_batch(self, key: Hashable) -> bool | None:
        """Whether the system of ``key`` runs vectorised batches (``None``: not known yet)."""
        return self._batch.get(key)

    def chunk_size(self, job: Job) -> int:
        if self._batch.get(job.factory.key):
            if job.chunk is None:
                job.chunk = -(-(job.limit() - job.next_index) // self.workers)
            return job.chunk
        return 1

    def tasks_left(self, job: Job) -> int:
        """Tasks the job's undispatched trials would make for workers."""
        left = max(0, job.limit() - job.next_index)
        if self._batch.get(job.factory.key):
            chunk = job.chunk or -(-left // self.workers)
            return -(-left // max(1, chunk)) + len(job.retry)
        return left + len(job.retry)

    def is_local(self, job: Job, jobs: list[Job]) -> bool:
        """The caller runs the job's remaining trials (see :mod:`.costs`); never a retried
        trial (its worker died: it could kill the caller)."""
        if not self.local or job.retry or not job.has_work():
            return False
        others = any(j is not job and j.has_work() for j in jobs)
        return self.costs.local(job.factory.key, job.limit() - job.next_index, self.tasks_left(job), others,
                                bool(self._batch.get(job.factory.key)), self.workers, self.workers_started)

    def take_local(self, job: Job, jobs: list[Job]) -> range | None:
        """Indices the caller runs now: others' one by one; a BatchSystem's remaining trials
        at once up to ``PROBE``, else ``PROBE`` (and ``2 PROBE``: a second batch size) first,
        then twice as many each time, deciding again after each (a grid's first rows need not
        cost what its middle does: the 400 x 400 pendulum grid's first 192 trials fail at once
        and promised a split too little, so it all stayed in the caller)."""
        if not self.is_local(job, jobs):
            return None
        size = 1
        key = job.factory.key
        if self._batch.get(key):
            size = job.limit() - job.next_index
            if size > PROBE:
                sizes = self.costs.sizes(key)
                if len(sizes) < 2:
                    size = PROBE if PROBE not in sizes else 2 * PROBE
                else:
                    size = min(size, max(PROBE, GROWTH * job.local_size))
        indices = job.next_chunk(size)
        job.served += len(indices)
        job.local_size = len(indices)
        return indices or None

    def next_task(self, jobs: list[Job], holds: tuple | None) -> tuple[Job, range] | None:
        """The job and indices an idle worker runs next; ``holds`` is the (key, parameters)
        state of its last task."""
        jobs = [j for j in jobs if j.has_work() and not self.is_local(j, jobs)]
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
