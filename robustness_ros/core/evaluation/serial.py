"""The serial backend: one worker, the calling thread, so nothing is pickled and a
BatchSystem's trials run as one vectorised ``run_batch`` call.

Concurrent callers take turns, one evaluation at a time (one worker could not run two at
once anyway), so a system's parameters change at most once per evaluation: a change
re-settles the system. A caller waiting for its turn still notices ``should_stop``.
"""

from __future__ import annotations

import os
import threading

from .backend import Backend, Done, Failed, Started
from .contract import Evaluation, as_disturbances, as_should_stop
from .dispatcher import POLL_INTERVAL, DispatchedPool
from .jobs import Job
from .trials import Task, TrialRunner, is_batch


class SerialBackend(Backend):
    """One in-thread worker: ``send`` keeps the task, ``poll`` runs it and reports."""

    size = 1
    in_caller_thread = True

    def __init__(self):
        self.runner = TrialRunner()
        self._pending: Task | None = None

    def send(self, slot: int, task: Task) -> None:
        self._pending = task

    def poll(self, timeout: float | None) -> list:
        task, self._pending = self._pending, None
        if task is None:
            return []
        try:
            self.runner.prepare(task)
        except Exception as exc:  # a bad system or parameters: the caller raises it
            return [Failed(0, task.id, exc)]
        results, batch = self.runner.run(task)
        return [Started(0, task.id), Done(0, task.id, results, batch)]

    def restart(self, slot: int) -> None:
        self.runner = TrialRunner()
        self._pending = None

    def worker_pids(self) -> list[int]:
        return [os.getpid()]


class SerialPool(DispatchedPool):
    """Runs trials in the calling thread (one evaluation at a time); vectorised for BatchSystems."""

    def __init__(self):
        self._serial = SerialBackend()
        self._turn = threading.Lock()
        super().__init__(self._serial)

    def evaluate(self, factory, disturbances, *, should_stop=None, **options) -> Evaluation:
        disturbances = as_disturbances(disturbances)
        should_stop = as_should_stop(should_stop)
        while not self._turn.acquire(timeout=POLL_INTERVAL):
            if should_stop is not None and should_stop():
                return Evaluation(cancelled=True)
        try:
            return super().evaluate(factory, disturbances, should_stop=should_stop, **options)
        finally:
            self._turn.release()

    def _prepare(self, job: Job) -> None:
        """Build the system here, so a bad one raises with its own traceback, and tell the
        scheduler whether it is a BatchSystem: then its trials go as one chunk from the start."""
        system = self._serial.runner.system(job.factory.key, job.factory, job.parameters)
        with self._cond:
            self.scheduler.learn(job.factory.key, is_batch(system))
