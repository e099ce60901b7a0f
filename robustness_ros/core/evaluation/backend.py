"""The interface of a transport under the dispatcher: worker slots that run tasks, and the
events they report.

A backend only starts workers, sends a task, polls for results and deaths, and kills; the
dispatcher decides everything else (what to send where, retries, timeouts, the stop rule).
Each of ``size`` slots holds one worker running at most one task. Events name their slot
and, where one is running, the task id, so the dispatcher can ignore news of a task it has
given up on. A backend reports only on the current worker of a slot: once a slot died or
was restarted, nothing more comes from its old worker.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model.system import TrialResult
from .trials import Task


@dataclass(frozen=True)
class Started:
    """The task's system is built and its trials began (``trial_timeout`` counts from here)."""

    slot: int
    task: int


@dataclass(frozen=True)
class Done:
    """The task's results in order; ``batch`` says its system runs vectorised batches."""

    slot: int
    task: int
    results: list[TrialResult]
    batch: bool


@dataclass(frozen=True)
class Failed:
    """The task's system could not be built or take its parameters: the caller raises ``error``."""

    slot: int
    task: int
    error: BaseException


@dataclass(frozen=True)
class Died:
    """The slot's worker died; its task, if any, is lost. The slot is empty until restarted."""

    slot: int


@dataclass(frozen=True)
class Broken:
    """Workers cannot be started at all: every caller fails with ``error``."""

    error: BaseException


Event = Started | Done | Failed | Died | Broken


class WorkerGone(Exception):
    """``send`` found the slot's worker dead; ``poll`` reports the death."""


class Backend:
    """Worker slots the dispatcher hands tasks to (see the module docstring)."""

    size: int = 1
    in_caller_thread: bool = False  # poll runs the tasks itself: the callers drive the dispatcher
    # a task past trial_timeout is retried on another worker once before it fails "timeout_wall"
    # (a remote worker that stops answering is more likely gone than its trial hung)
    retry_timeouts: bool = False

    def started(self, slot: int) -> bool:
        """The slot has a worker (a backend that starts them on demand has none before :meth:`start`)."""
        return True

    def start(self) -> None:
        """Start the workers of every slot that has none (on demand); called in a caller's thread."""

    def send(self, slot: int, task: Task) -> None:
        """Start ``task`` on the idle worker of ``slot``. Raises :class:`WorkerGone` when that
        worker is dead, any other exception when the task cannot be sent (e.g. not picklable)."""
        raise NotImplementedError

    def poll(self, timeout: float | None) -> list[Event]:
        """What happened, waiting at most ``timeout`` s for something (``None``: until an
        event or :meth:`wake`)."""
        raise NotImplementedError

    def wake(self) -> None:
        """End a :meth:`poll` that is waiting (new work arrived); callable from any thread."""

    def restart(self, slot: int) -> None:
        """Kill the slot's worker if it is alive and start a fresh one in its place."""
        raise NotImplementedError

    def worker_pids(self) -> list[int]:
        """Process ids of the current workers (tests and diagnostics)."""
        raise NotImplementedError

    def close(self) -> None:
        """Stop every worker (politely, then by force); idempotent."""
