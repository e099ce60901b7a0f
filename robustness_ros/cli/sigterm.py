"""SIGTERM ends a ``robustness`` command the way Ctrl-C does: by unwinding, so its logs are finalised.

Python's default for SIGTERM is to die on the spot, which leaves the MCAP log being written
without its summary (readable again only after ``robustness recover``). The command is
the application, so it decides what SIGTERM does (the log library installs no handler):
:func:`exit_on_sigterm` raises ``SystemExit(143)`` in the main thread, so ``with`` blocks
and ``finally`` clauses close the run's log and pool, the log library's ``atexit`` hook
closes any log left open, and the exit status is still the shell's 128 + SIGTERM.

The exception alone is not enough: raised while the interpreter runs a hook that swallows
exceptions (logging's at-fork handler, when a worker process is being forked at that moment;
a ``__del__``), it is printed and lost, and the run would go on to exit 0. So the handler also
records that SIGTERM came: a command's run polls :func:`terminating` as its ``should_stop``
(it stops at the next batch, closing its log as a cancelled run does), and
:func:`exit_if_terminating` then exits 143 instead of printing a result (``cli/main.py`` checks
once more after the command).

Not for the commands that start ROS (``replay``, ``send``, ``echo``): rclpy handles SIGTERM
itself and calls the previous Python handler from its own, so ours would turn its clean
shutdown into an exception.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

_received: int | None = None  # the signal that asked this command to end, once it came


def terminating() -> bool:
    """Whether SIGTERM came (the ``should_stop`` of a command's run)."""
    return _received is not None


def exit_if_terminating() -> None:
    """Raise ``SystemExit(143)`` if SIGTERM came, whether or not its exception got through:
    for after a run that stopped because of it, before anything is printed."""
    if _received is not None:
        raise SystemExit(128 + _received)


def _exit(signum, frame) -> None:  # noqa: ARG001 - the signal handler signature
    global _received
    _received = signum  # first: the exception below may be swallowed where it is raised
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def exit_on_sigterm() -> Iterator[None]:
    """While inside, SIGTERM raises ``SystemExit(143)`` in the main thread. Installed only
    from the main thread and only over Python's default (a handler the embedding program
    set wins); the default is restored on leaving."""
    global _received
    installed = False
    _received = None
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _exit)
        installed = True
    try:
        yield
    finally:
        if installed and signal.getsignal(signal.SIGTERM) is _exit:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
