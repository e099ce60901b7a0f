"""Ray backend of the evaluation pool: the same contract as :class:`~.pool.ProcessPool`,
with the workers as long-lived Ray actors, so trials can run on a cluster.

``RayPool(workers, address=None)`` keeps ``workers`` actors (1 CPU each). Each builds a
system once per factory key (:class:`~.pool.SystemCache`) and applies design parameters
only when they change, exactly like a process worker. Every actor runs one trial at a time
and a dispatcher thread hands the next trial to an idle actor, round-robin over the
concurrent callers, so fairness, stop-on-first-failure (trials after the deciding failure
are never submitted, running ones are discarded) and therefore the results for a seed are
the same as with the process pool.

Faults: a trial that raises or returns NaN is a failure with a reason (``run_one``); an
actor that dies (SIGKILL, segfault, node lost) is replaced and its trial retried once (a
second death is ``"worker_died"``); with ``trial_timeout`` a hung trial's actor is killed
and the trial is ``"timeout_wall"``. A system that cannot be built raises in the caller.

``address=None`` starts a local Ray instance listening on 127.0.0.1 only (no dashboard)
unless Ray is already initialised in this process; ``"host:port"`` (the head's GCS) or
``"auto"`` joins an existing cluster (its nodes need ``robustness_ros`` importable; with
token authentication the driver needs the cluster's token, e.g. ``RAY_AUTH_TOKEN``, as any
Ray driver does). ``ray://`` (Ray Client) is refused: tried with Ray 2.60, its server
started a second cluster and the run hung; run the driver on a cluster node instead.
Actors take 1 CPU each: a cluster
without ``workers`` free CPUs is an error at once. :meth:`close` kills the actors and
shuts Ray down only if this pool started it.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from dataclasses import dataclass, field

import ray

from .pool import (
    DispatchedPool,
    PoolError,
    SystemCache,
    TrialResult,
    _exception_reason,
    run_one,
)

WAIT = 0.02  # s, longest dispatcher wait (a new caller's trials wait at most this for an idle actor)

_ray_lock = threading.Lock()
_ray_users = 0            # open RayPools in this process
_ray_started_here = False  # this module called ray.init (so the last pool shuts Ray down)


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast on a ``host:port`` nobody listens on (ray.init would retry for minutes)."""
    host, sep, port = address.rpartition(":")
    if address == "auto" or not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ConnectionError(f"nothing answers at {address}: {exc.strerror or exc}") from None


def _init_local(workers: int) -> None:
    """A local instance on loopback only: Ray turns 127.0.0.1 into the machine's address
    unless it believes clusters are disabled, so say so for the duration of ray.init."""
    from ray._private import ray_constants

    cluster = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = cluster


def _acquire_ray(address: str | None, workers: int) -> None:
    global _ray_users, _ray_started_here
    with _ray_lock:
        if not ray.is_initialized():
            if address:
                _check_reachable(address)
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            else:
                _init_local(workers)
            _ray_started_here = True
        _ray_users += 1


def _release_ray() -> None:
    global _ray_users, _ray_started_here
    with _ray_lock:
        _ray_users -= 1
        if _ray_users == 0 and _ray_started_here:
            ray.shutdown()
            _ray_started_here = False


class TrialWorker:
    """The actor: a cache of built systems; ``prepare`` then ``run`` one trial at a time."""

    def __init__(self):
        self._cache = SystemCache()
        self._factories: dict = {}

    def pid(self) -> int:
        return os.getpid()

    def prepare(self, key, factory, parameters):
        """Build (once per key) and apply parameters; returns an exception instead of raising,
        so the caller re-raises the original error (an ExperimentError names its field)."""
        if factory is not None:
            self._factories[key] = factory
        try:
            self._cache.get(key, self._factories[key], parameters)
        except Exception as exc:
            try:
                import pickle

                pickle.dumps(exc)
                return exc
            except Exception:
                return PoolError(_exception_reason(exc))
        return None

    def run(self, key, disturbance, record) -> TrialResult:
        system = self._cache._systems[key]
        return run_one(system, disturbance, record)


_RemoteWorker = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(TrialWorker)


@dataclass
class _Actor:
    handle: object
    pid_ref: object
    task: tuple | None = None     # (job, index)
    ref: object = None            # the outstanding call
    phase: str = ""               # "prepare" or "run"
    started: float | None = None  # when the trial's run call was submitted
    keys: set = field(default_factory=set)  # factories this actor holds
    state: tuple | None = None    # (key, parameters) it last prepared


class RayPool(DispatchedPool):
    """``workers`` Ray actors, one trial at a time each, shared fairly by concurrent callers."""

    def __init__(self, workers: int = 2, *, address: str | None = None, trial_timeout: float | None = None,
                 start_timeout: float = 60.0):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        if trial_timeout is not None and not trial_timeout > 0:
            raise ValueError(f"trial_timeout must be > 0 s, got {trial_timeout!r}")
        if address is not None and not (isinstance(address, str) and address):
            raise ValueError(f"ray address must be 'auto' or the head's host:port, got {address!r}")
        if address is not None and address.startswith("ray://"):
            raise ValueError(f"ray address {address!r}: Ray Client (ray://) is not supported; run on a cluster "
                             "node and give the head's host:port (its GCS port, 6379 by default) or 'auto'")
        self.workers = workers
        self.trial_timeout = trial_timeout
        self.address = address
        try:
            _acquire_ray(address, workers)
        except Exception as exc:
            raise PoolError(f"cannot start or join Ray (address {address or 'local'}): {exc}") from None
        self._init_dispatch()
        self._closed = False
        self.replaced = 0
        self._actors = []
        try:
            self._start_actors(start_timeout)
        except BaseException:
            self._kill_actors()
            _release_ray()
            raise
        self._start_dispatcher("robustness-ray-pool")

    # -- public -------------------------------------------------------------

    def worker_pids(self) -> list[int]:
        """Process ids of the current actors (for tests and diagnostics; local Ray only)."""
        with self._lock:
            refs = [a.pid_ref for a in self._actors]
        return [int(p) for p in ray.get(refs, timeout=60)]

    def close(self) -> None:
        """Kill the actors and stop the dispatcher; shut Ray down if this pool started it."""
        with self._cond:
            if self._closing:
                return
            self._closing = True
            self._cond.notify_all()
        self._thread.join(timeout=5)
        self._kill_actors()
        self._closed = True
        _release_ray()

    def __del__(self):
        if getattr(self, "_closed", True) is False:
            try:
                self.close()
            except Exception:
                pass

    # -- internals (dispatcher thread, under the lock unless said otherwise) ------------

    def _start_actors(self, timeout: float) -> None:
        """Start the actors and wait until they run: a cluster without ``workers`` free CPUs
        is an error now, not a run that never progresses."""
        free = ray.available_resources().get("CPU", 0.0)
        if free < self.workers:
            raise PoolError(f"the Ray cluster has {free:g} free CPUs for {self.workers} workers "
                            f"(of {ray.cluster_resources().get('CPU', 0.0):g}); use fewer workers or more nodes")
        self._actors = [self._spawn() for _ in range(self.workers)]
        refs = [a.pid_ref for a in self._actors]
        ready, _ = ray.wait(refs, num_returns=len(refs), timeout=timeout)
        if len(ready) < len(refs):
            raise PoolError(f"only {len(ready)} of {self.workers} Ray workers started within {timeout:g} s "
                            f"(free CPUs: {ray.available_resources().get('CPU', 0.0):g})")
        ray.get(refs)  # an actor that died at start-up raises here

    def _kill_actors(self) -> None:
        for a in self._actors:
            try:
                ray.kill(a.handle, no_restart=True)
            except Exception:  # already dead, or Ray is gone
                pass
        self._actors = []

    def _spawn(self) -> _Actor:
        handle = _RemoteWorker.remote()
        return _Actor(handle, handle.pid.remote())

    def _next_task(self):
        """Round-robin over jobs with work left (fair to concurrent callers)."""
        jobs = [j for j in self._jobs if not j.closed]
        if not jobs:
            return None
        start = next(self._turn) % len(jobs)
        for job in jobs[start:] + jobs[:start]:
            index = job.next_task()
            if index is not None:
                return job, index
        return None

    def _submit_run(self, a: _Actor) -> None:
        job, index = a.task
        a.ref = a.handle.run.remote(job.factory.key, job.disturbances[index], job.record)
        a.phase = "run"
        a.started = time.monotonic()

    def _assign(self) -> None:
        for a in self._actors:
            if a.task is not None:
                continue
            task = self._next_task()
            if task is None:
                return
            job, index = task
            a.task = task
            job.executed += 1
            job.running += 1
            key = job.factory.key
            state = (key, tuple(sorted(job.parameters.items())))
            if a.state == state:
                self._submit_run(a)
            else:
                factory = None if key in a.keys else job.factory
                a.ref = a.handle.prepare.remote(key, factory, job.parameters)
                a.phase, a.started = "prepare", None
                a.keys.add(key)
                a.state = state

    def _finish(self, a: _Actor, result: TrialResult | None = None) -> None:
        job, index = a.task
        a.task, a.ref, a.phase, a.started = None, None, "", None
        job.running -= 1
        if result is not None:
            job.record_result(index, result)

    def _replace(self, a: _Actor) -> None:
        try:
            ray.kill(a.handle, no_restart=True)
        except Exception:
            pass
        self._actors[self._actors.index(a)] = self._spawn()
        self.replaced += 1

    def _on_death(self, a: _Actor) -> None:
        job, index = a.task
        self._finish(a)
        job.attempts[index] = job.attempts.get(index, 0) + 1
        if job.attempts[index] >= 2:
            job.record_result(index, TrialResult.failure("worker_died"))
        else:
            job.retry.appendleft(index)
        self._replace(a)

    def _on_ready(self, a: _Actor, value) -> None:
        job, _ = a.task
        if a.phase == "prepare":
            if value is None:
                if job.closed:
                    self._finish(a)  # the job ended while the system was being prepared
                else:
                    self._submit_run(a)
                return
            self._finish(a)
            a.keys.discard(job.factory.key)
            a.state = None
            job.error = value if isinstance(value, BaseException) else PoolError(str(value))
            return
        self._finish(a, value)

    def _dispatch(self) -> None:
        while True:
            with self._cond:
                if self._closing:
                    return
                self._assign()
                busy = {a.ref: a for a in self._actors if a.ref is not None}
                if not busy:
                    self._cond.wait(WAIT)
                    continue
            timeout = WAIT
            if self.trial_timeout is not None:
                starts = [a.started for a in busy.values() if a.started is not None]
                if starts:
                    timeout = min(timeout, max(0.0, min(starts) + self.trial_timeout - time.monotonic()))
            ready, rest = ray.wait(list(busy), num_returns=1, timeout=timeout)
            if ready and rest:
                ready += ray.wait(rest, num_returns=len(rest), timeout=0)[0]
            outcomes = []
            for ref in ready:
                try:
                    outcomes.append((busy[ref], ref, True, ray.get(ref)))
                except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError,
                        ray.exceptions.ObjectLostError):
                    outcomes.append((busy[ref], ref, False, None))
                except ray.exceptions.RayError as exc:  # e.g. a result that could not be deserialised
                    outcomes.append((busy[ref], ref, True, TrialResult.failure(_exception_reason(exc))))
            with self._cond:
                if self._closing:
                    return
                for a, ref, ok, value in outcomes:
                    if a not in self._actors or a.ref is not ref:
                        continue
                    if ok:
                        self._on_ready(a, value)
                    else:
                        self._on_death(a)
                if self.trial_timeout is not None:
                    now = time.monotonic()
                    for a in list(self._actors):
                        if a.started is not None and now - a.started > self.trial_timeout:
                            self._finish(a, TrialResult.failure("timeout_wall", wall_duration=self.trial_timeout))
                            self._replace(a)
                self._cond.notify_all()
