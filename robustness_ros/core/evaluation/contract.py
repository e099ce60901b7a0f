"""What every evaluation pool promises its callers, whatever runs the trials.

``pool.evaluate(factory, disturbances (n, d) physical, *, parameters=None, record=False,
stop_on_failure=True, should_stop=None, on_result=None, on_extra=None) -> Evaluation``:

- the trials run on the system ``factory`` builds, with the design ``parameters`` applied;
- with ``stop_on_failure`` (minRad's rule) the results are the prefix up to and including
  the lowest-index failure: later trials are not dispatched, so the results never depend on
  the number of workers or on timing;
- ``on_result(index, result)`` is called in the calling thread, in index order, for every
  decided trial; ``on_results(first, results)`` likewise for every newly decided run of them
  (a compiled batch's as a :class:`~..model.trial_batch.TrialBatch`: no record is built for
  a caller that only counts); ``should_stop`` (a callable or a ``threading.Event``) cancels the call;
- trials past the deciding failure that ran anyway (dispatched before it was known, or run
  in one vectorised batch with it) are *extra*: not counted, but real simulations a log may
  keep. With ``on_extra`` the call waits for the ones still running and then calls
  ``on_extra(index, result)`` in the calling thread, in index order, for each; without it
  running ones are abandoned. Either way ``Evaluation.extra`` has those that came back;
- several threads may evaluate through one pool at once;
- faults are failed trials with a reason (``exception: ...``, ``nan``, ``invalid_result``,
  ``worker_died``, ``timeout_wall``); a system that cannot be built raises in the caller.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..model.system import TrialResult
from ..model.trial_batch import outcomes
from .results import ResultList

OnResult = Callable[[int, TrialResult], None]
ShouldStop = Callable[[], bool]


class PoolError(RuntimeError):
    """The pool is closed or broken, or a task could not reach a worker."""


@dataclass
class Evaluation:
    """Outcome of one :meth:`EvaluationPool.evaluate` call.

    ``results`` holds the decided trials in order (a :class:`~.results.ResultList`: compiled
    batches' stay arrays until read): with ``stop_on_failure`` the prefix up to
    and including the first failure (all of them when every trial recovered), otherwise all.
    ``executed`` counts every simulation started for this call, including discarded ones and
    retries; ``cancelled`` says ``should_stop`` ended it early (``results`` is then partial).
    ``extra`` maps the index of each trial past the deciding failure that came back to its
    result (not counted; see the module docstring).
    """

    results: ResultList = field(default_factory=ResultList)
    executed: int = 0
    cancelled: bool = False
    extra: dict[int, TrialResult] = field(default_factory=dict)

    @property
    def first_failure(self) -> int | None:
        failed = np.flatnonzero(~outcomes(self.results))
        return int(failed[0]) if failed.size else None


class EvaluationPool:
    """Evaluates batches of trials; use as a context manager so workers are closed."""

    workers: int = 1

    def evaluate(self, factory, disturbances, *, parameters: Mapping[str, float] | None = None,
                 record: bool = False, stop_on_failure: bool = True, should_stop: ShouldStop | None = None,
                 on_result: OnResult | None = None, on_extra: OnResult | None = None,
                 on_results: Callable | None = None) -> Evaluation:
        """Run ``disturbances`` (physical, shape ``(n, d)``) on the system ``factory`` builds
        with ``parameters`` applied. ``on_result(index, result)`` is called in the calling
        thread, in index order, for every decided trial, ``on_extra`` likewise for the trials
        run past the deciding failure, ``on_results(first, results)`` for each newly decided run."""
        raise NotImplementedError

    def idle_workers(self) -> int:
        """Workers that no queued work waits for now: what a caller could use for trials it
        may need next (minRad's speculative ray points). A hint, never a promise."""
        return 0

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


def as_disturbances(disturbances) -> np.ndarray:
    """The ``(n, d)`` float array of an evaluate call (anything else is a ValueError)."""
    arr = np.asarray(disturbances, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"disturbances must have shape (n, d), got {arr.shape}")
    return arr


def check_workers(workers) -> int:
    """A pool's worker count: a positive integer."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    return workers


def check_trial_timeout(trial_timeout) -> float | None:
    """A per-trial wall-clock limit in seconds: ``None`` (no limit) or > 0."""
    if trial_timeout is not None and not trial_timeout > 0:
        raise ValueError(f"trial_timeout must be > 0 s, got {trial_timeout!r}")
    return trial_timeout
