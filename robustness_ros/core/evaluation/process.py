"""The process backend: ``workers`` local processes, each with its own pipe, one task at a
time each.

Workers are started with ``spawn`` (pybullet and rclpy do not like ``fork`` in threaded
processes), except in a pool whose caller runs trials too (``local``): there the workers are
started on demand, when a job first needs them, by forking the caller while its runner is
idle, so they inherit its imports and the systems it built and settled (start-up ~10 ms
instead of ~0.5-1.5 s of interpreter, imports, build and settle). A worker that replaces a dead
one is spawned. A worker ignores SIGINT: Ctrl-C in a terminal signals the whole process group
and the pool's owner decides what a stop means (cancel, close). What simulators print from C
(pybullet's banner) goes to stderr: the owner's stdout is for results (``--json``). Workers
that die at start-up three times in a row break the pool: under ``spawn`` that is almost
always a script without an ``if __name__ == '__main__':`` guard.
"""

from __future__ import annotations

import os
import signal
import sys
import time
import weakref
from dataclasses import dataclass
from multiprocessing import connection as mp_connection
from multiprocessing import get_context
from multiprocessing.reduction import ForkingPickler

from ..model.system import TrialResult
from .backend import Backend, Broken, Died, Done, Failed, Started, WorkerGone
from .contract import PoolError, check_trial_timeout, check_workers
from .dispatcher import DispatchedPool
from .trials import Task, TrialRunner, exception_reason, portable_error

STARTUP_DEATHS = 3  # workers dying before they report in, in a row, that break the pool


def _worker_main(conn, runner: TrialRunner | None = None, inherited: tuple = ()) -> None:
    """Worker process loop: receive a task, prepare its system, run it, send the results.
    A forked worker gets the caller's ``runner`` and closes the ``inherited`` pipe ends that
    are not its own (so that each worker sees its pipe close when the caller dies)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if runner is not None:  # forked: not the caller's handler (it would finalise the caller's log)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for c in inherited:
        c.close()
    try:
        os.dup2(2, 1)
    except OSError:  # no stderr to send it to: leave stdout as it is
        pass
    runner = runner or TrialRunner()
    conn.send(("ready",))
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        try:
            runner.prepare(task)
        except Exception as exc:  # a bad system or parameters: the caller raises it
            conn.send(("error", task.id, portable_error(exc)))
            continue
        conn.send(("start", task.id))
        results, batch = runner.run(task)
        try:
            conn.send(("done", task.id, results, batch))
        except Exception as exc:  # e.g. an unpicklable trajectory
            conn.send(("done", task.id, [TrialResult.failure(exception_reason(exc)) for _ in results], batch))


@dataclass
class _Worker:
    process: object
    conn: object
    ready: bool = False   # it started and reported in
    watched: bool = True  # False once its death is reported (until the slot is restarted)


def _kill_all(workers: list[_Worker | None]) -> None:
    for w in filter(None, workers):
        if w.process.is_alive():
            w.process.kill()
        w.process.join(timeout=2)


class ProcessBackend(Backend):
    """``workers`` processes; ``poll`` waits on their pipes, their exit sentinels and a wake pipe.
    With a ``runner`` (the caller's) they are forked from the caller by :meth:`start`."""

    def __init__(self, workers: int, start_method: str = "spawn", runner: TrialRunner | None = None):
        self.size = workers
        self._ctx = get_context(start_method)
        self._runner = runner
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._workers: list[_Worker | None] = [None] * workers
        self._startup_deaths = 0
        self._closed = False
        self._finalizer = weakref.finalize(self, _kill_all, self._workers)  # the list holds replacements too
        if runner is None:
            for slot in range(workers):
                self._workers[slot] = self._spawn()

    def _spawn(self, fork: bool = False) -> _Worker:
        ctx = get_context("fork") if fork else self._ctx
        parent, child = ctx.Pipe(duplex=True)
        if fork:
            inherited = (parent, self._wake_r, self._wake_w, *(w.conn for w in self._workers if w is not None))
            args = (child, self._runner, inherited)
            sys.stdout.flush()  # the child must not write what the caller's buffers hold
            sys.stderr.flush()
        else:
            args = (child,)
        proc = ctx.Process(target=_worker_main, args=args, name="robustness-worker", daemon=True)
        proc.start()
        child.close()
        return _Worker(proc, parent)

    def started(self, slot: int) -> bool:
        return self._workers[slot] is not None

    def start(self) -> None:
        """Fork the missing workers from this thread; the caller's runner must be idle."""
        for slot, w in enumerate(self._workers):
            if w is None and not self._closed:
                self._workers[slot] = self._spawn(fork=True)

    def send(self, slot: int, task: Task) -> None:
        payload = ForkingPickler.dumps(task)  # a pickling error is the caller's to report
        try:
            self._workers[slot].conn.send_bytes(payload)
        except (OSError, ValueError) as exc:
            raise WorkerGone(str(exc)) from None

    def wake(self) -> None:
        try:
            self._wake_w.send_bytes(b"x")
        except (OSError, ValueError):  # closed
            pass

    def poll(self, timeout: float | None) -> list:
        conns = {w.conn: n for n, w in enumerate(self._workers) if w is not None and w.watched}
        sentinels = {w.process.sentinel: n for n, w in enumerate(self._workers) if w is not None and w.watched}
        ready = mp_connection.wait([self._wake_r, *conns, *sentinels], timeout)
        if self._wake_r in ready:
            while self._wake_r.poll():
                self._wake_r.recv_bytes()
        events = []
        for obj in ready:
            if obj in conns:
                events += self._read(conns[obj])
        for obj in ready:
            if obj in sentinels:
                number = sentinels[obj]
                events += self._read(number)  # what it sent just before dying
                events.append(self._death(number))
        return events

    def _read(self, number: int) -> list:
        w, events = self._workers[number], []
        while True:
            try:
                if not w.conn.poll():
                    return events
                msg = w.conn.recv()
            except (EOFError, OSError):
                return events  # the sentinel reports the death
            kind = msg[0]
            if kind == "ready":
                w.ready = True
                self._startup_deaths = 0
            elif kind == "start":
                events.append(Started(number, msg[1]))
            elif kind == "done":
                events.append(Done(number, msg[1], msg[2], msg[3]))
            elif kind == "error":
                error = msg[2] if isinstance(msg[2], BaseException) else PoolError(str(msg[2]))
                events.append(Failed(number, msg[1], error))

    def _death(self, number: int):
        w = self._workers[number]
        w.watched = False
        if not w.ready:
            self._startup_deaths += 1
            if self._startup_deaths >= STARTUP_DEATHS:
                return Broken(PoolError(
                    "worker processes die at start-up (under the 'spawn' start method a script must guard "
                    "its entry point with `if __name__ == '__main__':`)"))
        return Died(number)

    def restart(self, slot: int) -> None:
        old = self._workers[slot]
        if old is None:
            return
        if old.process.is_alive():
            old.process.kill()
        old.process.join(timeout=1)
        try:
            old.conn.close()
        except OSError:
            pass
        self._workers[slot] = self._spawn()

    def worker_pids(self) -> list[int]:
        return [w.process.pid for w in self._workers if w is not None]

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        workers = [w for w in self._workers if w is not None]
        for w in workers:
            try:
                w.conn.send(None)
            except (OSError, ValueError):
                pass
        deadline = time.monotonic() + 2.0
        for w in workers:
            w.process.join(timeout=max(0.0, deadline - time.monotonic()))
        _kill_all(workers)
        for w in workers:
            w.conn.close()
        self._wake_r.close()
        self._wake_w.close()
        self._finalizer.detach()


class ProcessPool(DispatchedPool):
    """``workers`` processes, one task (a trial, or a chunk for a BatchSystem) at a time each,
    shared fairly by concurrent callers.

    ``trial_timeout`` (s, wall clock, measured from the trial's start inside the worker)
    kills a hung trial's worker and counts the trial as failed ``"timeout_wall"``.

    ``local=True``: the callers run trials themselves where workers would not pay (see
    :mod:`.costs`) and the workers are forked from the caller when a job first needs them.
    Trials run in the caller are not isolated: one that crashes the process crashes the
    caller, one that hangs cannot be stopped, so ``local`` excludes ``trial_timeout`` (a
    service keeps the default, ``False``).
    """

    def __init__(self, workers: int = 2, *, start_method: str = "spawn", trial_timeout: float | None = None,
                 local: bool = False):
        check_workers(workers)
        check_trial_timeout(trial_timeout)
        if local and trial_timeout is not None:
            raise ValueError("a pool whose caller runs trials (local=True) cannot stop a hung one: "
                             "trial_timeout needs local=False")
        runner = TrialRunner() if local else None
        super().__init__(ProcessBackend(workers, start_method, runner), trial_timeout=trial_timeout,
                         name="robustness-pool", local=runner)
