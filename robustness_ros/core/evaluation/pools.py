"""Choosing a pool: :func:`make_pool` for a worker count, :func:`open_pool` for a backend
name (what a long-running service is configured with), :func:`default_workers`."""

from __future__ import annotations

import os

from .contract import EvaluationPool, PoolError, check_workers
from .process import ProcessPool
from .serial import SerialPool

BACKENDS = ("process", "serial", "ray")


def make_pool(workers: int = 1, **kwargs) -> EvaluationPool:
    """The pool of one run: a :class:`SerialPool` for one worker, else a :class:`ProcessPool`
    (``kwargs`` go to it) whose caller runs the trials workers would not pay for and forks
    the workers when they do (``local``; not with a ``trial_timeout``, which needs every trial
    in a worker it can kill)."""
    check_workers(workers)
    if workers == 1:
        return SerialPool()
    kwargs.setdefault("local", kwargs.get("trial_timeout") is None)
    return ProcessPool(workers, **kwargs)


def open_pool(backend: str = "process", workers: int = 1, address: str | None = None,
              trial_timeout: float | None = None) -> EvaluationPool:
    """The evaluation pool a long-running service owns: ``serial``, ``process`` or ``ray``.
    ``trial_timeout`` (s, wall clock; process and ray) stops a hung trial as failed
    ``"timeout_wall"`` so one bad trial cannot hold a worker forever. A setting that cannot
    work (ray not installed, no cluster at ``address``, too few free CPUs) is a ValueError."""
    if backend == "serial":
        return SerialPool()
    if backend == "process":
        return ProcessPool(workers, trial_timeout=trial_timeout)
    if backend == "ray":
        try:
            from .ray_backend import RayPool
        except ImportError as exc:
            raise ValueError(f"backend ray is not available: {exc}") from None
        try:
            return RayPool(workers, address=address, trial_timeout=trial_timeout)
        except PoolError as exc:  # no cluster at that address, too few free CPUs: a setting to fix
            raise ValueError(f"backend ray: {exc}") from None
    raise ValueError(f"parameter backend: {backend!r} is not one of {list(BACKENDS)}")


def default_workers() -> int:
    """Cores available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1
