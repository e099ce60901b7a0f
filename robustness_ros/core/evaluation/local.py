"""The callers' side of a pool that lets them run trials in their own threads.

Each caller runs trials of its own job only, one task at a time for all callers (one
runner: the GIL would serialise two anyway), when the scheduler keeps the job in the caller
(:mod:`.costs`). The runner builds each system when its first job arrives, so a bad system
raises in the caller and the scheduler knows at once whether it is a BatchSystem. Workers
are started from a caller's thread when a job first needs them, with the runner idle: a
forked worker inherits the runner's systems as they are.

Lock order: the runner's lock, then the pool's; never the other way round.
"""

from __future__ import annotations

import threading

from .jobs import Job
from .trials import Task, TrialRunner, is_batch


class CallerRunner:
    """The runner the callers share, and the trials it ran."""

    def __init__(self, runner: TrialRunner):
        self.runner = runner
        self.lock = threading.Lock()
        self.trials = 0
        self.workers_started = False

    def build(self, pool, job: Job) -> None:
        """Build the job's system here and tell the scheduler whether it is a BatchSystem."""
        with self.lock:
            system = self.runner.build(job.factory.key, job.factory)
        with pool._cond:
            pool.scheduler.learn(job.factory.key, is_batch(system))

    def run(self, pool, job: Job) -> bool:
        """Run the job's next trials in this thread if they stay in the caller (True if it ran some)."""
        if not self.lock.acquire(blocking=False):
            return False
        indices, outcome = None, None
        try:
            with pool._cond:
                if not job.closed:
                    indices = pool.scheduler.take_local(job, pool._jobs)
                if indices is None:
                    return False
                job.executed += len(indices)
                job.running += 1
            task = Task(-1, job.factory.key, job.factory, job.parameters,
                        job.disturbances[indices.start:indices.stop], job.record)
            try:
                outcome = self.runner.run(task)
            except Exception as exc:  # the parameters could not be applied: the caller raises it
                outcome = exc
        finally:  # also on Ctrl-C in a trial: the job is closed by its caller
            self.lock.release()
            if indices is not None:
                self._record(pool, job, indices, outcome)
        return True

    def _record(self, pool, job: Job, indices: range, outcome) -> None:
        with pool._cond:
            job.running -= 1
            if isinstance(outcome, Exception):
                job.fail(outcome)
            elif outcome is not None:
                results, batch = outcome
                job.record_results(indices, results)
                pool.scheduler.learn(job.factory.key, batch)
                pool.scheduler.costs.observe(job.factory.key, results)
                self.trials += len(results)
            pool._cond.notify_all()

    def start_workers(self, pool, job: Job) -> None:
        """Start the backend's workers from this thread once a job needs them, the runner idle."""
        if self.workers_started:
            return
        with pool._cond:
            if not job.has_work() or pool.scheduler.is_local(job, pool._jobs):
                return
        with self.lock:
            if not self.workers_started and not pool._closing:
                pool._backend.start()
                self.workers_started = pool.scheduler.workers_started = True
        pool._backend.wake()
