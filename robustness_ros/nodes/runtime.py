"""Running a node until Ctrl-C or SIGTERM, then winding it down in the documented order.

The context starts without rclpy's signal handlers (they would shut ROS down at once, and a
goal interrupted that way can tell its client nothing: its feedback publisher is invalid and
its result is never sent). Instead the first SIGINT or SIGTERM only asks to stop
(:class:`StopSignals`); the spin loop sees it within :data:`WAKE` s, asks the node to stop
its work (``request_stop``: running goals end with their partial results, ABORTED; playback
ends) and keeps spinning while the node is ``busy()`` (at most its ``idle_timeout``) and
:data:`LINGER` s more, so results and last statuses reach the clients. Then it waits for the
executor's running callbacks, destroys the node (which closes its worker processes), shuts
the executor down and finally the context, so the process exits 0 with no "terminate called
without an active exception". A second signal forces the exit of a wind-down that hangs.
"""

from __future__ import annotations

import faulthandler
import signal
import sys
import time
from collections.abc import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

WAKE = 0.5     # s, longest a wait lasts before the loop looks at the signals and the context again
LINGER = 0.5   # s of spinning after the node went idle: its last results and statuses go out
IDLE_TIMEOUT = 10.0  # s a node without its own idle_timeout gets to finish its work


class StopSignals:
    """While inside, the first SIGINT or SIGTERM sets :attr:`caught` (its number) and calls
    :attr:`on_stop` (so a node whose callback holds the main thread hears it too); a second
    one raises KeyboardInterrupt, to force the exit of a wind-down that hangs. Installed from
    the main thread only (the clients use it too); the previous handlers come back on leaving."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.caught: int | None = None
        self.on_stop: Callable[[], None] | None = None
        self._previous: dict = {}

    def __call__(self) -> bool:
        return self.caught is not None

    def _handle(self, signum, _frame) -> None:
        if self.caught is not None:
            raise KeyboardInterrupt
        self.caught = signum
        if self.on_stop is not None:
            self.on_stop()

    def __enter__(self) -> StopSignals:
        import threading

        if threading.current_thread() is threading.main_thread():
            self._previous = {sig: signal.signal(sig, self._handle) for sig in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def run_node(make_node: Callable[[], Node], args=None, threads: int | None = None,
             until: Callable[[Node], Future] | None = None) -> int:
    """Create the node, spin it (on a MultiThreadedExecutor with ``threads``, or a
    single-threaded one for ``threads=1``) until a signal or until the future ``until(node)``
    is done, then wind down (see the module docstring); returns 0 (2 for invalid parameters
    at start-up)."""
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: every thread's stack on stderr
    with StopSignals() as stop:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = None
        executor = SingleThreadedExecutor() if threads == 1 else MultiThreadedExecutor(num_threads=threads)
        try:
            node = make_node()
            stop.on_stop = getattr(node, "request_stop", None)
            executor.add_node(node)
            _spin(executor, None if until is None else until(node), stop)
            if stop():
                _wind_down(executor, node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except RuntimeError:  # rclpy's RCLError when the context was shut down mid-wait
            if rclpy.ok():
                raise
        except (ValueError, ParameterException) as exc:  # invalid parameters at start-up: say what, no traceback
            print(f"{exc}", file=sys.stderr)
            return 2
        finally:
            # stop the work, let running callbacks finish, and only then destroy the node (an
            # entity destroyed under a running callback crashes rcl), the executor and the context
            if node is not None and hasattr(node, "request_stop"):
                node.request_stop()
            _wait_for_callbacks(executor, timeout=30.0)
            if node is not None:
                node.destroy_node()
            executor.shutdown(timeout_sec=5.0)
            rclpy.try_shutdown()
    return 0


def _spin(executor, future: Future | None, stop: StopSignals) -> None:
    """``executor.spin()`` (or until ``future``) until ``stop()``, no wait longer than :data:`WAKE`."""
    while executor.context.ok() and not stop() and (future is None or not future.done()):
        if future is None:
            executor.spin_once(timeout_sec=WAKE)
        else:
            executor.spin_until_future_complete(future, timeout_sec=WAKE)


def _wind_down(executor, node: Node) -> None:
    """Ask the node to stop its work and spin while it finishes (bounded), then a little more."""
    if hasattr(node, "request_stop"):
        node.request_stop()
    busy = getattr(node, "busy", lambda: False)
    deadline = time.monotonic() + getattr(node, "idle_timeout", IDLE_TIMEOUT)
    while executor.context.ok() and busy() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    linger = time.monotonic() + LINGER
    while executor.context.ok() and time.monotonic() < linger:
        executor.spin_once(timeout_sec=0.05)


def _wait_for_callbacks(executor, timeout: float) -> None:
    """Wait (bounded) until the callbacks a MultiThreadedExecutor handed to its thread pool
    have returned. rclpy's ``Executor.shutdown`` does not wait for them (Jazzy), so a node
    destroyed right after spin() ends may still be in use by a callback thread."""
    import threading

    pool = getattr(executor, "_executor", None)  # MultiThreadedExecutor's ThreadPoolExecutor
    if pool is None:
        return
    waiter = threading.Thread(target=pool.shutdown, kwargs={"wait": True}, daemon=True)
    waiter.start()
    waiter.join(timeout)
