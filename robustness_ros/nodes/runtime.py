"""Running a node until Ctrl-C or SIGTERM, then shutting down in the documented order.

rclpy's default signal handlers turn SIGINT and SIGTERM into a context shutdown; the
executor's spin then raises (Python's own SIGINT handler is replaced first by one that
does not raise, see :func:`_quiet_sigint`), we ask the node to stop its work (``request_stop``: running
goals return partial results, playback ends), wait for the executor's running callbacks,
destroy the node (which closes its worker processes), shut the executor down and finally
the context, so the process exits 0 with no "terminate called without an active
exception".
"""

from __future__ import annotations

import faulthandler
import signal
import sys
from collections.abc import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future


def run_node(make_node: Callable[[], Node], args=None, threads: int | None = None,
             until: Callable[[Node], Future] | None = None) -> int:
    """Create the node, spin it (on a MultiThreadedExecutor with ``threads``, or a
    single-threaded one for ``threads=1``) until shutdown or until the future ``until(node)``
    is done, then shut down cleanly; returns 0 (2 for invalid parameters at start-up)."""
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: every thread's stack on stderr
    previous_sigint = _quiet_sigint()  # before rclpy.init, which chains its handler to this one
    rclpy.init(args=args)
    node = None
    executor = SingleThreadedExecutor() if threads == 1 else MultiThreadedExecutor(num_threads=threads)
    try:
        node = make_node()
        executor.add_node(node)
        _spin(executor, None if until is None else until(node))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # rclpy's RCLError when a signal shuts the context down mid-wait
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
        signal.signal(signal.SIGINT, previous_sigint)
    return 0


def _quiet_sigint():
    """Make the first Ctrl-C only a shutdown. rclpy's handler shuts the context down and then
    calls the handler that was installed before it; Python's default raises KeyboardInterrupt
    wherever the main thread is, even inside a destructor ("Exception ignored in
    Future.__del__" on stderr) or in the shutdown sequence itself. A second Ctrl-C still
    raises, to force an exit when a shutdown hangs. Returns the handler it replaced."""
    pressed = []

    def on_sigint(signum, frame):
        if pressed:
            raise KeyboardInterrupt
        pressed.append(signum)

    return signal.signal(signal.SIGINT, on_sigint)


WAKE = 0.5  # s, longest a wait lasts before the loop looks at the context again


def _spin(executor, future: Future | None) -> None:
    """``executor.spin()`` (or until ``future``), but no wait lasts longer than :data:`WAKE`.
    rclpy's SIGTERM handling shuts the context down from its own thread and wakes the
    executor with a guard condition; when the wake comes before the shutdown the executor
    finds the context still fine and waits again, forever (seen as a rare minrad_server that
    ignored SIGTERM, its main thread in the wait). A bounded wait sees the shutdown next round."""
    while executor.context.ok() and (future is None or not future.done()):
        if future is None:
            executor.spin_once(timeout_sec=WAKE)
        else:
            executor.spin_until_future_complete(future, timeout_sec=WAKE)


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
