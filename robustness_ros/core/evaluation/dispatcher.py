"""The one dispatcher under every evaluation pool: it owns scheduling, retries, timeouts,
the stop rule and cancellation; a :class:`~.backend.Backend` only moves tasks to workers.

Each evaluate call becomes a :class:`~.jobs.Job`. A dispatch step hands tasks to idle
workers (:class:`~.scheduling.Scheduler` picks them), polls the backend and applies what it
reports: results are recorded, a worker that died is restarted and its trials retried once
(``worker_died`` after a second death), a trial running longer than ``trial_timeout`` is
killed with its worker (``timeout_wall``; retried once first on a backend whose workers are
remote, ``Backend.retry_timeouts``), a system that cannot be built fails its job, which
the caller raises. The caller reports its decided prefix in index order from its own thread.

The steps run in a dispatcher thread, or, for a backend that runs tasks in the calling
thread (serial), in the callers' threads. A dispatcher that fails fails every waiting caller
with the reason instead of leaving it waiting.

A pool given a ``local`` runner also lets each caller run its own job's trials in its thread
when the measured costs say a worker would not pay (:mod:`.costs`, :mod:`.local`).
"""

from __future__ import annotations

import itertools
import threading
import time
from dataclasses import dataclass, field

from ..model.system import TrialResult
from .backend import Backend, Broken, Died, Done, Failed, Started, WorkerGone
from .contract import Evaluation, EvaluationPool, PoolError, as_disturbances, as_should_stop
from .jobs import Job
from .local import CallerRunner
from .scheduling import Scheduler
from .trials import Task, TrialRunner

POLL_INTERVAL = 0.02  # s, how often a waiting caller checks should_stop
DRAIN_MIN, DRAIN_FACTOR = 30.0, 10.0  # a drain waits max(30 s, 10 x the job's longest trial) at most


@dataclass
class _Slot:
    """What the dispatcher knows about one worker."""

    task: Task | None = None     # the task it runs
    job: Job | None = None       # and whose trials they are
    indices: range = range(0)
    started: float | None = None  # when its trials started (trial_timeout)
    sent: float = 0.0             # when the task was sent (measured overhead)
    keys: set = field(default_factory=set)  # factories the worker holds
    holds: tuple | None = None    # (factory key, parameters) of the last task sent


class DispatchedPool(EvaluationPool):
    """An evaluation pool made of the dispatcher and a backend (see the module docstring)."""

    def __init__(self, backend: Backend, *, trial_timeout: float | None = None, name: str = "robustness-pool",
                 local: TrialRunner | None = None):
        self.workers = backend.size
        self.trial_timeout = trial_timeout
        self.replaced = 0  # workers restarted after a death or a timeout
        self.scheduler = Scheduler(backend.size, local=local is not None)
        self._local = None if local is None else CallerRunner(local)
        self._backend = backend
        self._slots = [_Slot() for _ in range(backend.size)]
        self._jobs: list[Job] = []
        self._task_ids = itertools.count()
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._closing = False
        self._broken: PoolError | None = None
        self._wheel = threading.Lock()  # callers' threads: one of them runs a dispatch step at a time
        self._thread = None
        if not backend.in_caller_thread:
            self._thread = threading.Thread(target=self._dispatch_loop, name=name, daemon=True)
            self._thread.start()

    # -- public -------------------------------------------------------------

    def evaluate(self, factory, disturbances, *, parameters=None, record=False, stop_on_failure=True,
                 should_stop=None, on_result=None, on_extra=None, on_results=None) -> Evaluation:
        disturbances = as_disturbances(disturbances)
        should_stop = as_should_stop(should_stop)
        out = Evaluation()
        if len(disturbances) == 0:
            return out
        with self._cond:
            self._check_usable()
        if should_stop is not None and should_stop():
            out.cancelled = True
            return out
        job = Job(factory, disturbances, parameters, record, stop_on_failure)
        self._prepare(job)
        with self._cond:
            self._check_usable()
            self._jobs.append(job)
            remote = self._for_workers(job)
        if remote:
            self._backend.wake()
        reported = 0
        try:
            while True:
                self._progress(job)
                with self._cond:
                    k, done, error = job.decided_count, job.decided(), job.error
                    new = job.results.pieces(reported, k)
                    if not done and error is None and job.running == 0 and not job.has_work():
                        error = PoolError(f"internal error: trials {job.missing()[:10]} were dispatched but no "
                                          "result came back")
                if error is not None:
                    raise error
                for first, piece in new:
                    out.results.extend(piece)
                    if on_results is not None:
                        on_results(first, piece)
                    if on_result is not None:
                        for i, r in enumerate(piece, first):
                            on_result(i, r)
                reported = k
                if done:
                    break
                if should_stop is not None and should_stop():
                    out.cancelled = True
                    break
                if self._closing:
                    raise PoolError("the pool was closed during an evaluation")
                if self._thread is not None and not self._thread.is_alive():
                    raise self._broken or PoolError("the evaluation pool's dispatcher stopped")
            if on_extra is not None and job.stopped:
                self._drain(job, should_stop)
        finally:
            with self._cond:
                job.closed = True  # running tasks of it are discarded when they come back
                out.executed = job.executed
                out.extra = job.extra()
                if job in self._jobs:
                    self._jobs.remove(job)
        if on_extra is not None:
            for i, r in out.extra.items():
                on_extra(i, r)
        return out

    @property
    def local_trials(self) -> int:
        """Trials the callers ran in their own threads."""
        return 0 if self._local is None else self._local.trials

    def idle_workers(self) -> int:
        """Slots without a task, less the tasks queued jobs still have for them."""
        if self._backend.in_caller_thread:
            return 0
        with self._cond:
            free = sum(1 for slot in self._slots if slot.task is None)
            queued = sum(self.scheduler.tasks_left(j) for j in self._jobs if j.has_work())
        return max(0, free - queued)

    def worker_pids(self) -> list[int]:
        """Process ids of the current workers (for tests and diagnostics)."""
        return self._backend.worker_pids()

    def close(self) -> None:
        """Stop the dispatcher and the workers; idempotent."""
        with self._cond:
            if self._closing:
                return
            self._closing = True
            self._cond.notify_all()
        self._backend.wake()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self._backend.close()

    # -- the caller's side ----------------------------------------------------

    def _prepare(self, job: Job) -> None:
        """Called in the caller's thread before the job is queued: with a local runner, build
        the system here (a bad one raises in the caller)."""
        if self._local is not None:
            self._local.build(self, job)

    def _for_workers(self, job: Job) -> bool:
        """The job has trials for workers (else waking the dispatcher thread only costs the
        caller the GIL)."""
        return job.has_work() and not (self._local is not None and self.scheduler.is_local(job, self._jobs))

    def _check_usable(self) -> None:
        if self._closing:
            raise PoolError("the pool is closed")
        if self._broken is not None:
            raise self._broken
        if self._thread is not None and not self._thread.is_alive():
            raise PoolError("the evaluation pool's dispatcher stopped")

    def _progress(self, job: Job) -> None:
        """Let ``job`` advance: run its trials here if they stay in the caller, else wait for
        news from the dispatcher thread, or run a dispatch step in this thread when the callers
        drive it."""
        if self._local is not None:
            if self._local.run(self, job):
                with self._cond:
                    remote = self._for_workers(job)
                if remote:  # what is left of the job goes to workers now
                    self._backend.wake()
                return
            self._local.start_workers(self, job)
        if self._thread is not None:
            with self._cond:
                if not job.decided():  # (another caller's local task ending notifies too)
                    self._cond.wait(POLL_INTERVAL)
            return
        if not job.decided():
            self._drive()

    def _drain(self, job: Job, should_stop) -> None:
        """Wait until the tasks of a job decided by its failure come back (their trials past
        the failure are extra), unless the call is stopped or the pool fails meanwhile. Only
        for the log: a trial that hangs past the failure (no ``trial_timeout``) is abandoned
        after ``max(DRAIN_MIN, DRAIN_FACTOR x`` the longest trial so far), not waited for."""
        longest = job.results.longest_wall()
        deadline = time.monotonic() + max(DRAIN_MIN, DRAIN_FACTOR * longest)
        while time.monotonic() < deadline:
            with self._cond:
                if job.running == 0 or job.error is not None or self._closing or self._broken is not None:
                    return
                if self._thread is not None:
                    self._cond.wait(POLL_INTERVAL)
            if self._thread is None:
                self._drive()
            elif not self._thread.is_alive():
                return
            if should_stop is not None and should_stop():
                return

    def _drive(self) -> None:
        """Run one dispatch step in this caller's thread (backends that run tasks in the caller)."""
        if not self._wheel.acquire(timeout=POLL_INTERVAL):
            return
        try:
            self._step(wait=False)
        except Exception as exc:
            self._break(PoolError(f"the evaluation pool's dispatcher failed: {exc!r}"))
        except BaseException:  # Ctrl-C in a trial this thread ran: free its worker, then stop
            with self._cond:
                for slot in self._slots:
                    if slot.task is not None:
                        self._finish(slot)
            raise
        finally:
            self._wheel.release()

    # -- the dispatcher's side --------------------------------------------------

    def _dispatch_loop(self) -> None:
        try:
            while not self._closing:
                self._step(wait=True)
        except BaseException as exc:
            self._break(PoolError(f"the evaluation pool's dispatcher failed: {exc!r}"))

    def _step(self, wait: bool) -> None:
        """Hand out tasks, poll the backend (without the lock), apply what it reports."""
        with self._cond:
            if self._closing:
                return
            self._assign()
            timeout = self._poll_timeout() if wait else 0.0
        events = self._backend.poll(timeout)
        with self._cond:
            if self._closing:
                return
            for event in events:
                self._apply(event)
            self._enforce_timeouts()
            self._cond.notify_all()

    def _break(self, error: PoolError) -> None:
        with self._cond:
            self._broken = self._broken or error
            for job in self._jobs:
                job.fail(self._broken)
            self._cond.notify_all()

    def _assign(self) -> None:
        if self._broken is not None:
            return
        for number, slot in enumerate(self._slots):
            if slot.task is not None or not self._backend.started(number):
                continue
            picked = self.scheduler.next_task(self._jobs, slot.holds)
            if picked is None:
                return
            job, indices = picked
            key = job.factory.key
            task = Task(next(self._task_ids), key, None if key in slot.keys else job.factory, job.parameters,
                        job.disturbances[indices.start:indices.stop], job.record)
            try:
                self._backend.send(number, task)
            except WorkerGone:
                job.unsent(indices)  # the death is reported by the next poll
                continue
            except Exception as exc:  # pickling: a lambda, a local function, an open handle ...
                job.fail(PoolError(f"cannot send the system factory to a worker ({exc}); functions and "
                                   "factories must be picklable (defined at module level)"))
                continue
            slot.keys.add(key)
            slot.holds = job.state
            slot.task, slot.job, slot.indices, slot.started = task, job, indices, None
            slot.sent = time.monotonic()
            job.executed += len(indices)
            job.running += 1

    def _poll_timeout(self) -> float | None:
        """Until the first running task's ``trial_timeout`` allowance ends (``None``: no limit)."""
        if self.trial_timeout is None:
            return None
        ends = [s.started + self._allowance(s) for s in self._slots if s.started is not None]
        return max(0.0, min(ends) - time.monotonic()) if ends else None

    def _allowance(self, slot: _Slot) -> float:
        """Wall-clock allowance of a slot's task: ``trial_timeout`` per trial in it."""
        return self.trial_timeout * len(slot.indices)

    def _current(self, number: int, task_id: int) -> _Slot | None:
        """The slot, if it still runs that task (else the news is stale)."""
        slot = self._slots[number]
        return slot if slot.task is not None and slot.task.id == task_id else None

    def _apply(self, event) -> None:
        match event:
            case Started(number, task_id):
                if slot := self._current(number, task_id):
                    slot.started = time.monotonic()
            case Done(number, task_id, results, batch):
                if slot := self._current(number, task_id):
                    self.scheduler.learn(slot.task.key, batch)
                    self.scheduler.costs.observe(slot.task.key, results, time.monotonic() - slot.sent)
                    self._finish(slot, results)
            case Failed(number, task_id, error):
                if slot := self._current(number, task_id):
                    job, key = slot.job, slot.task.key
                    self._finish(slot)
                    slot.keys.discard(key)  # it may hold a half-built system: send the factory again
                    slot.holds = None
                    job.fail(error)
            case Died(number):
                slot = self._slots[number]
                if slot.task is not None:
                    job, indices = slot.job, slot.indices
                    self.scheduler.costs.mark_unsafe(slot.task.key)
                    self._finish(slot)
                    job.lost(indices)
                self._restart(number)
            case Broken(error):
                self._broken = self._broken or error
                for job in self._jobs:
                    job.fail(self._broken)

    def _finish(self, slot: _Slot, results: list[TrialResult] | None = None) -> None:
        job, indices = slot.job, slot.indices
        slot.task, slot.job, slot.indices, slot.started = None, None, range(0), None
        job.running -= 1
        if results:
            job.record_results(indices, results)

    def _restart(self, number: int) -> None:
        self._backend.restart(number)
        self._slots[number] = _Slot()
        self.replaced += 1

    def _enforce_timeouts(self) -> None:
        if self.trial_timeout is None:
            return
        now = time.monotonic()
        for number, slot in enumerate(self._slots):
            if slot.started is not None and now - slot.started > self._allowance(slot):
                if self._backend.retry_timeouts:  # run again elsewhere once (see Backend.retry_timeouts)
                    job, indices = slot.job, slot.indices
                    self._finish(slot)
                    job.lost(indices, "timeout_wall", wall_duration=self.trial_timeout)
                else:
                    self._finish(slot, [TrialResult.failure("timeout_wall", wall_duration=self.trial_timeout)
                                        for _ in slot.indices])
                self._restart(number)
