"""Evaluation pool: runs batches of disturbed trials on systems, serially or in processes.

One small interface (:meth:`EvaluationPool.evaluate`) with two backends:

- :class:`SerialPool` runs trials in the calling thread and uses a system's vectorised
  ``run_batch`` when it has one (ODE batch systems).
- :class:`ProcessPool` keeps ``workers`` processes (``spawn`` start method: pybullet and
  rclpy do not like ``fork`` in threaded processes), each with its own pipe, and sends one
  trial at a time to an idle worker. Several threads (e.g. concurrent ROS goals) may
  evaluate through one pool at once; their trials are dispatched round-robin, each job's
  trials in order, so no goal starves and there are never more processes than ``workers``.

Workers build a system once per factory (:class:`ExperimentSystemFactory`,
:class:`CallableSystemFactory`, or any picklable callable with a ``key``), cache it by the
factory's ``key`` and call ``set_parameters`` only when the design parameters change.

Faults become failed trials with a reason, never a crash of the caller: a trial that raises
is ``"exception: ..."``, one that returns NaN or a non-boolean is ``"nan"`` /
``"invalid_result: ..."``, a worker that dies (SIGKILL, segfault) is replaced and its trial
retried once (a second death is ``"worker_died"``), and with ``trial_timeout`` a hung trial
is killed and counted as ``"timeout_wall"``. Building the system failing (a bad
experiment) is an error and is raised in the caller.

With ``stop_on_failure`` (minRad's rule) a batch is decided by its lowest-index failing
trial: trials after it are not dispatched, and those already running are discarded, so the
returned results do not depend on the number of workers or on timing.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import threading
import time
import traceback
import uuid
import weakref
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from multiprocessing import connection as mp_connection
from multiprocessing import get_context

import numpy as np

from ..model.system import TrialResult

OnResult = Callable[[int, TrialResult], None]
ShouldStop = Callable[[], bool]
POLL_INTERVAL = 0.02  # s, how often a waiting caller checks should_stop
AFFINITY = 4  # a worker may stay with its system/parameters while that job is < AFFINITY * workers trials ahead


# ---------------------------------------------------------------------------
# factories: picklable recipes that build a system inside a worker


class ExperimentSystemFactory:
    """Builds the system of an experiment (``build_system``) from its resolved document,
    so a worker process rebuilds exactly the experiment the caller holds, overrides and all."""

    def __init__(self, raw: Mapping, source: str = ""):
        import yaml

        self.raw = dict(raw)
        self.source = source
        self.key = ("experiment", yaml.safe_dump(self.raw, sort_keys=True))

    @classmethod
    def from_experiment(cls, experiment) -> ExperimentSystemFactory:
        return cls(experiment.raw, experiment.source)

    @classmethod
    def from_name(cls, name_or_path: str, overrides: Mapping | None = None) -> ExperimentSystemFactory:
        from ..model.experiment import load_experiment

        return cls.from_experiment(load_experiment(name_or_path, overrides))

    def __call__(self):
        from ..model.experiment import parse_experiment
        from ..systems import build_system

        return build_system(parse_experiment(self.raw, source=self.source))


class CallableSystem:
    """A :class:`~robustness_ros.core.system.System` around a plain function:
    ``recovers(s) -> bool`` per physical disturbance, or ``batch(S) -> bool array`` for
    ``(n, d)`` disturbances (then it is also a BatchSystem)."""

    def __init__(self, space, recovers: Callable | None = None, batch: Callable | None = None):
        if recovers is None and batch is None:
            raise ValueError("CallableSystem needs recovers= or batch=")
        self.space = space
        self._recovers = recovers
        self._batch = batch
        if batch is None:
            self.run_batch = None  # not a BatchSystem: the pool runs trials one by one

    def set_parameters(self, values: Mapping[str, float]) -> None:
        """A plain function has no design parameters."""

    def run_trial(self, disturbance: np.ndarray, record: bool = False) -> TrialResult:
        if self._recovers is None:
            return self.run_batch(np.asarray(disturbance, dtype=float)[None, :])[0]
        return as_trial_result(self._recovers(np.asarray(disturbance, dtype=float)))

    def run_batch(self, disturbances: np.ndarray, record: bool = False) -> list[TrialResult]:  # noqa: F811
        out = np.asarray(self._batch(np.asarray(disturbances, dtype=float)))
        if out.shape != (len(disturbances),):
            raise ValueError(f"batch function returned shape {out.shape}, expected ({len(disturbances)},)")
        return [as_trial_result(v) for v in out]


class CallableSystemFactory:
    """Picklable recipe for a :class:`CallableSystem` (the functions must be picklable,
    i.e. module-level, for a process pool)."""

    def __init__(self, space, recovers: Callable | None = None, batch: Callable | None = None):
        self.space = space
        self.recovers = recovers
        self.batch = batch
        self.key = ("callable", uuid.uuid4().hex)

    def __call__(self) -> CallableSystem:
        return CallableSystem(self.space, self.recovers, self.batch)


# ---------------------------------------------------------------------------
# running one trial safely (shared by both backends)


def as_trial_result(value) -> TrialResult:
    """Normalise what a system returned: a TrialResult or a boolean; NaN and anything else
    count as failures with a reason."""
    if isinstance(value, TrialResult):
        if isinstance(value.recovered, (bool, np.bool_)):
            value.recovered = bool(value.recovered)
            return value
        value = value.recovered
    if isinstance(value, (bool, np.bool_)):
        return TrialResult(recovered=bool(value))
    if isinstance(value, (float, np.floating)) and math.isnan(value):
        return TrialResult.failure("nan")
    return TrialResult.failure(f"invalid_result: {value!r:.60}")


def _exception_reason(exc: BaseException) -> str:
    return f"exception: {type(exc).__name__}: {exc}"[:300]


class SystemCache:
    """Systems by factory key, with the design parameters last applied to each."""

    def __init__(self):
        self._systems: dict = {}
        self._params: dict = {}

    def get(self, key, factory, parameters: Mapping[str, float] | None):
        if key not in self._systems:
            self._systems[key] = factory()
        system = self._systems[key]
        params = dict(parameters or {})
        if self._params.get(key) != params:
            system.set_parameters(params)
            self._params[key] = params
        return system


def run_one(system, disturbance: np.ndarray, record: bool) -> TrialResult:
    """Run one trial; exceptions and bad return values become failures with a reason."""
    start = time.perf_counter()
    try:
        result = as_trial_result(system.run_trial(np.asarray(disturbance, dtype=float), record))
    except Exception as exc:  # a faulty trial is a failed trial, not a crashed run
        result = TrialResult.failure(_exception_reason(exc))
    if not result.wall_duration:
        result.wall_duration = time.perf_counter() - start
    return result


def run_many(system, disturbances: np.ndarray, record: bool) -> list[TrialResult]:
    """Run a batch with ``run_batch`` when the system has one, else trial by trial; a batch
    that raises or returns the wrong count falls back to single trials (same outcomes)."""
    batch = getattr(system, "run_batch", None)
    if batch is not None and len(disturbances) > 1:
        start = time.perf_counter()
        try:
            results = [as_trial_result(r) for r in batch(np.asarray(disturbances, dtype=float), record)]
            if len(results) == len(disturbances):
                wall = (time.perf_counter() - start) / len(results)
                for r in results:
                    r.wall_duration = r.wall_duration or wall
                return results
        except Exception:
            pass
    return [run_one(system, s, record) for s in disturbances]


# ---------------------------------------------------------------------------
# the interface


@dataclass
class Evaluation:
    """Outcome of one :meth:`EvaluationPool.evaluate` call.

    ``results`` holds the decided trials in order: with ``stop_on_failure`` the prefix up to
    and including the first failure (all of them when every trial recovered), otherwise all.
    ``executed`` counts every simulation started for this call, including discarded ones and
    retries; ``cancelled`` says ``should_stop`` ended it early (``results`` is then partial).
    """

    results: list[TrialResult] = field(default_factory=list)
    executed: int = 0
    cancelled: bool = False

    @property
    def first_failure(self) -> int | None:
        return next((i for i, r in enumerate(self.results) if not r.recovered), None)


class EvaluationPool:
    """Evaluates batches of trials; use as a context manager so workers are closed."""

    workers: int = 1

    def evaluate(self, factory, disturbances, *, parameters: Mapping[str, float] | None = None,
                 record: bool = False, stop_on_failure: bool = True, should_stop: ShouldStop | None = None,
                 on_result: OnResult | None = None) -> Evaluation:
        """Run ``disturbances`` (physical, shape ``(n, d)``) on the system ``factory`` builds
        with ``parameters`` applied. ``on_result(index, result)`` is called in the calling
        thread, in index order, for every decided trial."""
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def as_should_stop(stop) -> ShouldStop | None:
    """Accept a ``should_stop()`` callable or a ``threading.Event`` (set = stop)."""
    if stop is None or callable(stop):
        return stop
    if hasattr(stop, "is_set"):
        return stop.is_set
    raise TypeError(f"should_stop must be a callable or a threading.Event, got {stop!r}")


def _as_batch(disturbances) -> np.ndarray:
    arr = np.asarray(disturbances, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"disturbances must have shape (n, d), got {arr.shape}")
    return arr


class SerialPool(EvaluationPool):
    """Runs trials in the calling thread (one goal at a time); vectorised for BatchSystems."""

    workers = 1

    def __init__(self):
        self._cache = SystemCache()
        self._lock = threading.Lock()

    def evaluate(self, factory, disturbances, *, parameters=None, record=False, stop_on_failure=True,
                 should_stop=None, on_result=None) -> Evaluation:
        disturbances = _as_batch(disturbances)
        should_stop = as_should_stop(should_stop)
        out = Evaluation()
        with self._lock:
            if should_stop is not None and should_stop():
                out.cancelled = True
                return out
            system = self._cache.get(factory.key, factory, parameters)
            if getattr(system, "run_batch", None) is not None:
                results = run_many(system, disturbances, record)
                out.executed = len(results)
            else:
                results = []
                for s in disturbances:
                    if should_stop is not None and should_stop():
                        out.cancelled = True
                        break
                    results.append(run_one(system, s, record))
                    out.executed += 1
                    if stop_on_failure and not results[-1].recovered:
                        break
        for i, r in enumerate(results):
            out.results.append(r)
            if on_result is not None:
                on_result(i, r)
            if stop_on_failure and not r.recovered:
                break
        return out


# ---------------------------------------------------------------------------
# the process backend


def _worker_main(conn) -> None:
    """Worker process loop: receive a task, build/cache the system, run, send the result.

    Ctrl-C in a terminal signals the whole process group; the pool's owner decides what a
    stop means (cancel, close), so a worker ignores SIGINT instead of dying mid-trial. What
    simulators print from C (pybullet's banner) goes to stderr: the owner's stdout is for
    results (``--json``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        os.dup2(2, 1)
    except OSError:  # no stderr to send it to: leave stdout as it is
        pass
    cache = SystemCache()
    factories: dict = {}
    conn.send(("ready",))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        task_id, key, factory, parameters, disturbances, record = msg
        if factory is not None:
            factories[key] = factory
        try:
            system = cache.get(key, factories[key], parameters)
        except Exception as exc:  # a bad system or parameters: the caller raises it
            try:
                conn.send(("error", task_id, exc, traceback.format_exc()))
            except Exception:
                conn.send(("error", task_id, RuntimeError(_exception_reason(exc)), traceback.format_exc()))
            continue
        conn.send(("start", task_id))
        if len(disturbances) == 1:
            results = [run_one(system, disturbances[0], record)]
        else:
            results = run_many(system, disturbances, record)
        batch = getattr(system, "run_batch", None) is not None
        try:
            conn.send(("done", task_id, results, batch))
        except Exception as exc:  # e.g. an unpicklable trajectory
            conn.send(("done", task_id, [TrialResult.failure(_exception_reason(exc))] * len(results), batch))


class PoolError(RuntimeError):
    """The pool is closed, or a worker could not build the system."""


@dataclass
class _Worker:
    process: object
    conn: object
    task: tuple | None = None        # (job, [indices]) being run
    started: float | None = None     # when the trial started (for trial_timeout)
    keys: set = field(default_factory=set)  # factories this worker already holds
    ready: bool = False              # the process started and reported in
    state: tuple | None = None       # (factory key, parameters) of the last task sent


class _Job:
    """One evaluate() call: its trials, what is dispatched, what came back."""

    def __init__(self, factory, disturbances, parameters, record, stop_on_failure):
        self.factory = factory
        self.disturbances = disturbances
        self.parameters = dict(parameters or {})
        self.record = record
        self.stop_on_failure = stop_on_failure
        self.n = len(disturbances)
        self.next_index = 0
        self.retry: deque[int] = deque()
        self.attempts: dict[int, int] = {}
        self.results: dict[int, TrialResult] = {}
        self.min_failure = self.n  # lowest failing index seen
        self.executed = 0
        self.running = 0
        self.closed = False        # decided or cancelled: nothing more is dispatched
        self.error: BaseException | None = None
        self.served = 0            # trials dispatched (for fair scheduling)
        self.state = (factory.key, tuple(sorted(self.parameters.items())))

    def has_work(self) -> bool:
        return bool(self.retry) or self.next_index < self.limit()

    def limit(self) -> int:
        return self.min_failure if self.stop_on_failure else self.n

    def next_task(self) -> int | None:
        if self.closed:
            return None
        while self.retry:
            i = self.retry.popleft()
            if i < self.limit():
                return i
        if self.next_index < self.limit():
            self.next_index += 1
            return self.next_index - 1
        return None

    def next_chunk(self, size: int) -> list[int]:
        """Up to ``size`` consecutive undispatched indices (retries go alone)."""
        first = self.next_task()
        if first is None or first != self.next_index - 1:
            return [] if first is None else [first]
        stop = min(self.limit(), first + max(1, size))
        self.next_index = stop
        return list(range(first, stop))

    def record_result(self, index: int, result: TrialResult) -> None:
        if self.closed or index in self.results:
            return
        self.results[index] = result
        if not result.recovered:
            self.min_failure = min(self.min_failure, index)

    def prefix(self) -> int:
        """Length of the decided prefix."""
        k = 0
        while k in self.results:
            if self.stop_on_failure and not self.results[k].recovered:
                return k + 1
            k += 1
        return k

    def decided(self) -> bool:
        k = self.prefix()
        return self.error is not None or k == self.n or (
            self.stop_on_failure and k > 0 and not self.results[k - 1].recovered)


class DispatchedPool(EvaluationPool):
    """The caller side shared by the process and Ray backends: ``evaluate`` queues a
    :class:`_Job` and reports its decided prefix while a dispatcher thread (``_dispatch``,
    written by the backend) hands trials to workers and records their results under
    ``_cond``. A dispatcher that fails fails every waiting caller with the reason."""

    def _init_dispatch(self) -> None:
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._jobs: list[_Job] = []
        self._turn = itertools.count()
        self._closing = False
        self._broken: PoolError | None = None

    def _start_dispatcher(self, name: str) -> None:
        self._thread = threading.Thread(target=self._dispatch_loop, name=name, daemon=True)
        self._thread.start()

    def _dispatch(self) -> None:
        raise NotImplementedError

    def _notify_dispatcher(self) -> None:
        """Tell the dispatcher a job arrived (called under ``_cond``)."""
        self._cond.notify_all()

    def _dispatch_loop(self) -> None:
        try:
            self._dispatch()
        except BaseException as exc:
            with self._cond:
                self._broken = PoolError(f"the evaluation pool's dispatcher failed: {exc!r}")
                for job in self._jobs:
                    job.error = job.error or self._broken
                self._cond.notify_all()

    def evaluate(self, factory, disturbances, *, parameters=None, record=False, stop_on_failure=True,
                 should_stop=None, on_result=None) -> Evaluation:
        disturbances = _as_batch(disturbances)
        should_stop = as_should_stop(should_stop)
        job = _Job(factory, disturbances, parameters, record, stop_on_failure)
        out = Evaluation()
        if job.n == 0:
            return out
        with self._cond:
            if self._closing:
                raise PoolError("the pool is closed")
            if self._broken is not None:
                raise self._broken
            if not self._thread.is_alive():
                raise PoolError("the evaluation pool's dispatcher stopped")
            self._jobs.append(job)
            self._notify_dispatcher()
        reported = 0
        try:
            while True:
                with self._cond:
                    if not job.decided():
                        self._cond.wait(POLL_INTERVAL)
                    k = job.prefix()
                    done = job.decided()
                    new = [(i, job.results[i]) for i in range(reported, k)]
                    error = job.error
                    if not done and error is None and job.running == 0 and not job.has_work():
                        missing = [i for i in range(job.limit()) if i not in job.results]
                        error = PoolError(f"internal error: trials {missing[:10]} were dispatched but no result "
                                          "came back")
                if error is not None:
                    raise error
                for i, r in new:
                    out.results.append(r)
                    if on_result is not None:
                        on_result(i, r)
                reported = k
                if done:
                    break
                if should_stop is not None and should_stop():
                    out.cancelled = True
                    break
                if self._closing:
                    raise PoolError("the pool was closed during an evaluation")
                if not self._thread.is_alive():
                    raise self._broken or PoolError("the evaluation pool's dispatcher stopped")
        finally:
            with self._cond:
                job.closed = True
                out.executed = job.executed
                if job in self._jobs:
                    self._jobs.remove(job)
        return out


class ProcessPool(DispatchedPool):
    """``workers`` processes, one task (a trial, or a chunk for a BatchSystem) at a time each,
    shared fairly by concurrent callers.

    ``trial_timeout`` (s, wall clock, measured from the trial's start inside the worker)
    kills a hung trial's worker and counts the trial as failed ``"timeout_wall"``.
    """

    def __init__(self, workers: int = 2, *, start_method: str = "spawn", trial_timeout: float | None = None):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        if trial_timeout is not None and not trial_timeout > 0:
            raise ValueError(f"trial_timeout must be > 0 s, got {trial_timeout!r}")
        self.workers = workers
        self.trial_timeout = trial_timeout
        self._ctx = get_context(start_method)
        self._init_dispatch()
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._workers: list[_Worker] = [self._spawn() for _ in range(workers)]
        self.replaced = 0  # workers replaced after a death or a timeout
        self._batch_keys: dict = {}  # factory key -> the system has run_batch (learnt from workers)
        self._startup_deaths = 0
        self._start_dispatcher("robustness-pool")
        self._finalizer = weakref.finalize(self, ProcessPool._kill_all, self._workers)  # replacements too

    # -- public -------------------------------------------------------------

    def worker_pids(self) -> list[int]:
        """Process ids of the current workers (for tests and diagnostics)."""
        with self._lock:
            return [w.process.pid for w in self._workers]

    def close(self) -> None:
        """Stop the workers (politely, then by force) and the dispatcher; idempotent."""
        with self._cond:
            if self._closing:
                return
            self._closing = True
            self._cond.notify_all()
        self._wake()
        self._thread.join(timeout=5)
        with self._lock:
            workers = list(self._workers)
        for w in workers:
            try:
                w.conn.send(None)
            except (OSError, ValueError):
                pass
        deadline = time.monotonic() + 2.0
        for w in workers:
            w.process.join(timeout=max(0.0, deadline - time.monotonic()))
        self._kill_all(workers)
        for w in workers:
            w.conn.close()
        self._wake_r.close()
        self._wake_w.close()
        self._finalizer.detach()

    # -- internals ----------------------------------------------------------

    @staticmethod
    def _kill_all(workers) -> None:
        for w in workers:
            if w.process.is_alive():
                w.process.kill()
            w.process.join(timeout=2)

    def _spawn(self) -> _Worker:
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(target=_worker_main, args=(child,), name="robustness-worker", daemon=True)
        proc.start()
        child.close()
        return _Worker(proc, parent)

    def _notify_dispatcher(self) -> None:
        self._wake()

    def _wake(self) -> None:
        try:
            self._wake_w.send_bytes(b"x")
        except (OSError, ValueError):
            pass

    def _next_task(self, worker: _Worker | None = None):
        """The next task for an idle worker, fair to concurrent callers: the job served least
        so far goes first, except that a job whose system and parameters the worker already
        holds may go first while it is fewer than ``AFFINITY * workers`` trials ahead (so workers do not
        re-apply parameters, and re-settle, on every trial of interleaved goals). A
        BatchSystem's trials go in chunks (one share of the job per worker, vectorised by
        ``run_batch``), others one at a time."""
        jobs = [j for j in self._jobs if not j.closed and j.has_work()]
        if not jobs:
            return None
        start = next(self._turn) % len(jobs)
        jobs = sorted(jobs[start:] + jobs[:start], key=lambda j: j.served)  # stable: ties rotate
        if worker is not None and worker.state is not None:
            near = [j for j in jobs if j.served < jobs[0].served + AFFINITY * len(self._workers)
                    and j.state == worker.state]
            jobs = near + [j for j in jobs if j not in near]
        for job in jobs:
            size = 1
            if self._batch_keys.get(job.factory.key):
                size = -(-(job.limit() - job.next_index) // len(self._workers))
            indices = job.next_chunk(size)
            if indices:
                job.served += len(indices)
                return job, indices
        return None

    def _assign(self) -> None:
        for w in self._workers:
            if w.task is not None:
                continue
            task = self._next_task(w)
            if task is None:
                return
            job, indices = task
            key = job.factory.key
            msg = (id(job), key, None if key in w.keys else job.factory, job.parameters,
                   job.disturbances[indices], job.record)
            try:
                w.conn.send(msg)
            except (OSError, ValueError):
                job.retry.extendleft(reversed(indices))  # the death is handled when its sentinel fires
                continue
            except Exception as exc:  # pickling: a lambda, a local function, an open handle ...
                job.error = PoolError(f"cannot send the system factory to a worker process ({exc}); functions "
                                      "and factories must be picklable (defined at module level)")
                job.closed = True
                continue
            w.keys.add(key)
            w.state = job.state
            w.task = (job, indices)
            w.started = None
            job.executed += len(indices)
            job.running += 1

    def _finish(self, w: _Worker, results: list[TrialResult] | None = None) -> None:
        job, indices = w.task
        w.task, w.started = None, None
        job.running -= 1
        for index, result in zip(indices, results or [], strict=False):
            job.record_result(index, result)

    def _replace(self, w: _Worker) -> None:
        try:
            w.conn.close()
        except OSError:
            pass
        w.process.join(timeout=1)
        new = self._spawn()
        self._workers[self._workers.index(w)] = new
        self.replaced += 1

    def _on_death(self, w: _Worker) -> None:
        if not w.ready:
            self._startup_deaths += 1
            if self._startup_deaths >= 3:
                self._broken = PoolError(
                    "worker processes die at start-up (under the 'spawn' start method a script must guard "
                    "its entry point with `if __name__ == '__main__':`)")
                for job in self._jobs:
                    job.error = job.error or self._broken
                self._workers.remove(w)
                return
        if w.task is not None:
            job, indices = w.task
            self._finish(w)
            for index in reversed(indices):  # retried one by one, in order
                job.attempts[index] = job.attempts.get(index, 0) + 1
                if job.attempts[index] >= 2:
                    job.record_result(index, TrialResult.failure("worker_died"))
                else:
                    job.retry.appendleft(index)
        self._replace(w)

    def _allowed(self, w: _Worker) -> float:
        """Wall-clock allowance of the worker's task: ``trial_timeout`` per trial in it."""
        return self.trial_timeout * len(w.task[1])

    def _on_timeout(self, w: _Worker) -> None:
        w.process.kill()
        self._finish(w, [TrialResult.failure("timeout_wall", wall_duration=self.trial_timeout)] * len(w.task[1]))
        self._replace(w)

    def _on_message(self, w: _Worker) -> bool:
        """Handle one message if there is one; False when there is none (or EOF)."""
        try:
            if not w.conn.poll():
                return False
            msg = w.conn.recv()
        except (EOFError, OSError):
            return False  # the sentinel reports the death
        kind = msg[0]
        if kind == "ready":
            w.ready = True
            self._startup_deaths = 0
            return True
        if w.task is None:
            return True
        if kind == "start":
            w.started = time.monotonic()
        elif kind == "done":
            self._batch_keys[w.task[0].factory.key] = msg[3]
            self._finish(w, msg[2])
        elif kind == "error":
            job, _ = w.task
            self._finish(w)
            exc = msg[2] if isinstance(msg[2], BaseException) else PoolError(str(msg[2]))
            job.error = exc
            w.keys.discard(job.factory.key)
        return True

    def _dispatch(self) -> None:
        while True:
            with self._cond:
                if self._closing:
                    return
                self._assign()
                waits = {w.conn: w for w in self._workers}
                sentinels = {w.process.sentinel: w for w in self._workers}
                timeout = None
                if self.trial_timeout is not None:
                    ends = [w.started + self._allowed(w) for w in self._workers if w.started is not None]
                    if ends:
                        timeout = max(0.0, min(ends) - time.monotonic())
                    elif waits:
                        timeout = 0.05  # a trial is about to start; check again soon
            ready = mp_connection.wait([self._wake_r, *waits, *sentinels], timeout)
            with self._cond:
                if self._closing:
                    return
                if self._wake_r in ready:
                    while self._wake_r.poll():
                        self._wake_r.recv_bytes()
                for obj in ready:
                    if obj in waits and waits[obj] in self._workers:
                        self._on_message(waits[obj])
                for obj in ready:
                    if obj in sentinels and sentinels[obj] in self._workers:
                        w = sentinels[obj]
                        while self._on_message(w):  # messages sent just before dying
                            pass
                        self._on_death(w)
                if self.trial_timeout is not None:
                    now = time.monotonic()
                    for w in list(self._workers):
                        if w.started is not None and now - w.started > self._allowed(w):
                            self._on_timeout(w)
                self._cond.notify_all()


def make_pool(workers: int = 1, **kwargs) -> EvaluationPool:
    """A :class:`SerialPool` for one worker, else a :class:`ProcessPool`."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    return SerialPool() if workers == 1 else ProcessPool(workers, **kwargs)


def default_workers() -> int:
    """Cores available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1
