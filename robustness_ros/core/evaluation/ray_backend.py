"""The Ray backend: the workers are long-lived Ray actors (1 CPU each), so trials can run
on a cluster; scheduling, retries, timeouts and the stop rule are the dispatcher's, as for
processes, so a seed gives the same results as with the process pool.

``RayPool(workers, address=None)``: ``address=None`` starts a local Ray instance listening
on 127.0.0.1 only (no dashboard) unless Ray is already initialised in this process;
``"host:port"`` (the head's GCS) or ``"auto"`` joins an existing cluster (its nodes need
``robustness_ros`` importable; with token authentication the driver needs the cluster's
token, e.g. ``RAY_AUTH_TOKEN``, as any Ray driver does). ``ray://`` (Ray Client) is refused:
tried with Ray 2.60, its server started a second cluster and the run hung; run the driver on
a cluster node instead. A cluster without ``workers`` free CPUs is an error at once. The pool
does not wait for its actors to start (2-4 s locally): each gets work once it is up, so the
first trials run on the first actor up, and actors not up within ``start_timeout`` break the
pool with a message saying how many started.
:meth:`RayPool.close` kills the actors and shuts Ray down only if this pool started it.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from dataclasses import dataclass

import ray

from ..model.system import TrialResult
from .backend import Backend, Broken, Died, Done, Failed, Started
from .contract import PoolError, check_trial_timeout, check_workers
from .dispatcher import DispatchedPool
from .trials import Task, TrialRunner, exception_reason, portable_error

WAIT = 0.02  # s, longest wait on busy actors (Ray cannot be woken: a new caller waits at most this)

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


class TrialActor:
    """The actor: a :class:`TrialRunner`. A task is two calls submitted together, ``prepare``
    (build the system, apply parameters) then ``run``, so the dispatcher learns when the
    trials start (``trial_timeout`` counts from there, not from a slow build)."""

    def __init__(self):
        self._runner = TrialRunner()

    def pid(self) -> int:
        return os.getpid()

    def prepare(self, task: Task) -> BaseException | None:
        """``None``, or the build error (returned, not raised: the caller re-raises it)."""
        try:
            self._runner.prepare(task)
        except Exception as exc:
            return portable_error(exc)
        return None

    def run(self, task: Task) -> tuple[list[TrialResult], bool] | None:
        """The task's results and whether its system is a BatchSystem (``None`` when it could not be prepared)."""
        return self._runner.run(task) if self._runner.is_prepared(task) else None


_RemoteActor = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(TrialActor)
_DEATHS = (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError, ray.exceptions.ObjectLostError)


@dataclass
class _Actor:
    handle: object
    pid_ref: object
    task: Task | None = None
    prepare_ref: object = None  # outstanding until the trials start
    run_ref: object = None
    up: bool = False            # its pid call returned: it runs


class RayBackend(Backend):
    """``workers`` actors; ``poll`` waits on their outstanding calls."""

    def __init__(self, workers: int, address: str | None = None, start_timeout: float = 60.0):
        self.size = workers
        try:
            _acquire_ray(address, workers)
        except Exception as exc:
            raise PoolError(f"cannot start or join Ray (address {address or 'local'}): {exc}") from None
        self._woken = threading.Event()
        self._closed = False
        self._actors: list[_Actor] = []
        self._start_timeout = start_timeout
        self._deadline = time.monotonic() + start_timeout
        try:
            self._start_actors()
        except BaseException:
            self._kill_actors()
            _release_ray()
            raise

    def _start_actors(self) -> None:
        """Start the actors without waiting for them: a cluster without ``workers`` free CPUs
        is an error now, not a run that never progresses."""
        free = ray.available_resources().get("CPU", 0.0)
        if free < self.size:
            raise PoolError(f"the Ray cluster has {free:g} free CPUs for {self.size} workers "
                            f"(of {ray.cluster_resources().get('CPU', 0.0):g}); use fewer workers or more nodes")
        self._actors = [self._spawn() for _ in range(self.size)]

    def started(self, slot: int) -> bool:
        return self._actors[slot].up

    def _coming_up(self, ready: set) -> list:
        """Mark the actors whose pid call returned as up; an actor that died starting, or
        actors still down at the deadline, break the pool."""
        for a in self._actors:
            if not a.up and a.pid_ref in ready:
                try:
                    ray.get(a.pid_ref)
                except ray.exceptions.RayError as exc:
                    return [Broken(PoolError(f"a Ray worker died starting: {exc}"))]
                a.up = True
        down = sum(not a.up for a in self._actors)
        if down and time.monotonic() > self._deadline:
            return [Broken(PoolError(f"only {self.size - down} of {self.size} Ray workers started within "
                                     f"{self._start_timeout:g} s (free CPUs: "
                                     f"{ray.available_resources().get('CPU', 0.0):g})"))]
        return []

    def _spawn(self) -> _Actor:
        handle = _RemoteActor.remote()
        return _Actor(handle, handle.pid.remote())

    def _kill_actors(self) -> None:
        for a in self._actors:
            try:
                ray.kill(a.handle, no_restart=True)
            except Exception:  # already dead, or Ray is gone
                pass
        self._actors = []

    def send(self, slot: int, task: Task) -> None:
        a = self._actors[slot]
        prepare = a.handle.prepare.remote(task)  # an unpicklable factory raises here
        a.task, a.prepare_ref, a.run_ref = task, prepare, a.handle.run.remote(task)

    def wake(self) -> None:
        self._woken.set()

    def poll(self, timeout: float | None) -> list:
        calls = [ref for a in self._actors if a.task is not None for ref in (a.prepare_ref, a.run_ref)
                 if ref is not None]
        calls += [a.pid_ref for a in self._actors if not a.up]
        if not calls:
            if self._woken.wait(timeout):
                self._woken.clear()
            return []
        wait = WAIT if timeout is None else min(timeout, WAIT)
        ready, rest = ray.wait(calls, num_returns=1, timeout=wait)
        if ready and rest:
            ready += ray.wait(rest, num_returns=len(rest), timeout=0)[0]
        ready = set(ready)
        events = self._coming_up(ready)
        for number, a in enumerate(self._actors):
            if a.task is not None and a.prepare_ref in ready:
                events += self._prepared(number, a)
            if a.task is not None and a.prepare_ref is None and a.run_ref in ready:
                events += self._ran(number, a)
        return events

    @staticmethod
    def _get(ref) -> tuple[bool, object]:
        """(the actor is alive, the call's value or the RayError it raised)."""
        try:
            return True, ray.get(ref)
        except _DEATHS:
            return False, None
        except ray.exceptions.RayError as exc:  # e.g. a value that could not be deserialised
            return True, exc

    def _prepared(self, number: int, a: _Actor) -> list:
        alive, value = self._get(a.prepare_ref)
        task, a.prepare_ref = a.task, None
        if not alive:
            return [self._death(number)]
        if value is None:
            return [Started(number, task.id)]
        a.task, a.run_ref = None, None  # its run call returns None
        error = value if isinstance(value, BaseException) else PoolError(str(value))
        return [Failed(number, task.id, error)]

    def _ran(self, number: int, a: _Actor) -> list:
        alive, value = self._get(a.run_ref)
        task, a.task, a.run_ref = a.task, None, None
        if not alive:
            return [self._death(number)]
        if isinstance(value, tuple):
            return [Done(number, task.id, *value)]
        reason = exception_reason(value) if isinstance(value, BaseException) else f"invalid_result: {value!r:.60}"
        return [Done(number, task.id, [TrialResult.failure(reason) for _ in task.disturbances], False)]

    def _death(self, number: int) -> Died:
        a = self._actors[number]
        a.task, a.prepare_ref, a.run_ref = None, None, None
        return Died(number)

    def restart(self, slot: int) -> None:
        try:
            ray.kill(self._actors[slot].handle, no_restart=True)
        except Exception:
            pass
        self._actors[slot] = self._spawn()
        self._deadline = max(self._deadline, time.monotonic() + self._start_timeout)

    def worker_pids(self) -> list[int]:
        return [int(p) for p in ray.get([a.pid_ref for a in list(self._actors)], timeout=60)]

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._kill_actors()
        _release_ray()


class RayPool(DispatchedPool):
    """``workers`` Ray actors, one task at a time each, shared fairly by concurrent callers.

    ``trial_timeout`` (s, wall clock, from the trial's start in the actor) kills a hung
    trial's actor and counts the trial as failed ``"timeout_wall"``."""

    def __init__(self, workers: int = 2, *, address: str | None = None, trial_timeout: float | None = None,
                 start_timeout: float = 60.0):
        check_workers(workers)
        check_trial_timeout(trial_timeout)
        if address is not None and not (isinstance(address, str) and address):
            raise ValueError(f"ray address must be 'auto' or the head's host:port, got {address!r}")
        if address is not None and address.startswith("ray://"):
            raise ValueError(f"ray address {address!r}: Ray Client (ray://) is not supported; run on a cluster "
                             "node and give the head's host:port (its GCS port, 6379 by default) or 'auto'")
        self.address = address
        super().__init__(RayBackend(workers, address, start_timeout), trial_timeout=trial_timeout,
                         name="robustness-ray-pool")

    def __del__(self):
        if getattr(self, "_closing", True) is False:
            try:
                self.close()
            except Exception:
                pass
