"""Where one run's records go and when it stops: the run context, made once per run.

A run reports every decided trial (:class:`~..model.records.TrialRecord`), every iteration
(:class:`~..model.records.IterationRecord`) and the trials that ran but count for nothing
(``counted`` False: past a batch's deciding failure, or run ahead and never asked for), and it
asks whether to stop. Who hears them are the context's sinks: the run's MCAP log first (once it
is open), then the caller's (ROS feedback, a progress bar, an optimiser's counter), given as
objects with ``trial`` and ``iteration`` methods (and optionally ``extra``) or as plain
callbacks. ``should_stop`` (a callable or a ``threading.Event``) is normalised here, once. The
engine (:class:`~.session.Session`) and the attractor check talk to the context only.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from ..evaluation.contract import as_should_stop
from ..model.records import IterationRecord, TrialRecord

OnTrial = Callable[[TrialRecord], None]
OnIteration = Callable[[IterationRecord], None]
ShouldStop = Callable[[], bool] | threading.Event


def _never() -> bool:
    return False


class RunContext:
    """The sinks of one run and its stop condition (see the module docstring). ``log`` is the
    run's log (a ``RunLog``; None: none), which hears every record first and keeps the trials
    that count for nothing while it writes."""

    def __init__(self, *sinks, on_trial: OnTrial | None = None, on_iteration: OnIteration | None = None,
                 on_extra: OnTrial | None = None, should_stop: ShouldStop | None = None):
        self._trial = [s.trial for s in sinks] + ([on_trial] if on_trial is not None else [])
        self._iteration = [s.iteration for s in sinks] + ([on_iteration] if on_iteration is not None else [])
        self._extra = [s.extra for s in sinks if hasattr(s, "extra")] + ([on_extra] if on_extra is not None else [])
        self.should_stop: Callable[[], bool] = as_should_stop(should_stop) or _never
        self.log = None

    @property
    def wants_extra(self) -> bool:
        """Whether a sink keeps the trials that count for nothing (the pool then waits for them)."""
        return bool(self._extra) or (self.log is not None and self.log.enabled)

    def trial(self, record: TrialRecord) -> None:
        if self.log is not None:
            self.log.trial(record)
        for sink in self._trial:
            sink(record)

    def iteration(self, record: IterationRecord) -> None:
        if self.log is not None:
            self.log.iteration(record)
        for sink in self._iteration:
            sink(record)

    def extra(self, record: TrialRecord) -> None:
        if self.log is not None and self.log.enabled:
            self.log.trial(record)
        for sink in self._extra:
            sink(record)
