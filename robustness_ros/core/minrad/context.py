"""Where one run's records go and when it stops: the run context, built once at the edge.

A run reports every decided trial (:class:`~..model.records.TrialRecord`), every iteration
(:class:`~..model.records.IterationRecord`) and the trials that ran but count for nothing
(``counted`` False: past a batch's deciding failure, or run ahead and never asked for), and it
asks whether to stop. The callers that care (the MCAP log, ROS feedback, a progress bar, an
optimiser's per-candidate log) are *sinks* of one :class:`RunContext`; ``should_stop`` (a
callable or a ``threading.Event``) is normalised here, once. The engine
(:class:`~.session.Session`) and the attractor check talk to the context only.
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
    """The sinks of one run and its stop condition (see the module docstring)."""

    def __init__(self, *, on_trial: OnTrial | None = None, on_iteration: OnIteration | None = None,
                 on_extra: OnTrial | None = None, should_stop: ShouldStop | None = None):
        self._trial = [on_trial] if on_trial is not None else []
        self._iteration = [on_iteration] if on_iteration is not None else []
        self._extra = [on_extra] if on_extra is not None else []
        self.should_stop: Callable[[], bool] = as_should_stop(should_stop) or _never

    def with_sinks(self, *, on_trial: OnTrial | None = None, on_iteration: OnIteration | None = None,
                   on_extra: OnTrial | None = None) -> RunContext:
        """This context with more sinks served first (the run's log, opened once the attractor
        check is done); this one is unchanged."""
        out = RunContext(should_stop=self.should_stop)
        for mine, theirs, sink in ((out._trial, self._trial, on_trial), (out._iteration, self._iteration, on_iteration),
                                   (out._extra, self._extra, on_extra)):
            mine.extend(([sink] if sink is not None else []) + theirs)
        return out

    @property
    def wants_extra(self) -> bool:
        """Whether a sink keeps the trials that count for nothing (the pool then waits for them)."""
        return bool(self._extra)

    def trial(self, record: TrialRecord) -> None:
        for sink in self._trial:
            sink(record)

    def iteration(self, record: IterationRecord) -> None:
        for sink in self._iteration:
            sink(record)

    def extra(self, record: TrialRecord) -> None:
        for sink in self._extra:
            sink(record)
