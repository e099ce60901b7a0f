"""SIGTERM ends a ``robustness`` command the way Ctrl-C does: by unwinding, so its logs are finalised.

Python's default for SIGTERM is to die on the spot, which leaves the MCAP log being written
without its summary (readable again only after ``robustness recover``). The command is
the application, so it decides what SIGTERM does (the log library installs no handler):
:func:`exit_on_sigterm` raises ``SystemExit(143)`` in the main thread, so ``with`` blocks
and ``finally`` clauses close the run's log and pool, the log library's ``atexit`` hook
closes any log left open, and the exit status is still the shell's 128 + SIGTERM.

Not for the commands that start ROS (``replay``, ``send``, ``echo``): rclpy handles SIGTERM
itself and calls the previous Python handler from its own, so ours would turn its clean
shutdown into an exception.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


def _exit(signum, frame) -> None:  # noqa: ARG001 - the signal handler signature
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def exit_on_sigterm() -> Iterator[None]:
    """While inside, SIGTERM raises ``SystemExit(143)`` in the main thread. Installed only
    from the main thread and only over Python's default (a handler the embedding program
    set wins); the default is restored on leaving."""
    installed = False
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _exit)
        installed = True
    try:
        yield
    finally:
        if installed and signal.getsignal(signal.SIGTERM) is _exit:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
