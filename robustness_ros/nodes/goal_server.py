"""The action-server lifecycle the minrad server and the optimizer node share.

A :class:`GoalServer` serves one action (structured like ros2/examples'
``minimal_action_server``: goal, cancel and execute callbacks on a reentrant callback group
of a multi-threaded executor, so goals run concurrently). It accepts every goal; a subclass's
:meth:`~GoalServer.execute_goal` asks the core to validate it and ends an invalid one ABORTED
at once with a message naming the field (:meth:`~GoalServer.reject`). The base counts the
goals running, ends them when the node stops (:meth:`~GoalServer.request_stop`: each returns
its partial result, ABORTED, while the node still spins, see runtime.py; then
:meth:`~GoalServer.destroy_node` waits until they returned), aborts a goal the shutdown
interrupted, and keeps deep request queues and the finished goals' results for
``result_timeout`` seconds. Beside the action it offers ``<action>/_alive`` (:data:`ALIVE_QOS`):
a topic nobody publishes on whose DDS liveliness lapses :data:`ALIVE_LEASE` s after the
process is gone, however it ended (SIGKILL too), which :class:`~.goals.GoalClient` watches.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import LivelinessPolicy, QoSProfile
from std_msgs.msg import Empty

from ..core.model.options import RequestError

# goal/result/cancel requests waiting to be taken: rclpy's default keeps 10, so a burst of
# more goals than that silently lost some (the soak test sends 16 at once)
REQUEST_QUEUE = QoSProfile(depth=256)
RESULT_TIMEOUT = 900  # s a finished goal's result stays available (rclpy's default)
ALIVE_LEASE = 1.0  # s after which a server process that is gone (even SIGKILLed) is known to be gone
ALIVE_QOS = QoSProfile(depth=1, liveliness=LivelinessPolicy.AUTOMATIC,
                       liveliness_lease_duration=Duration(seconds=ALIVE_LEASE))


def alive_topic(action_name: str) -> str:
    """The liveliness topic of an action's server (hidden: a segment starts with ``_``)."""
    return f"{action_name}/_alive"


class GoalServer(Node):
    """A node serving one action whose goals run concurrently until done, cancelled or the
    node stops. Subclasses implement :meth:`execute_goal` and call :meth:`serve` once their
    resources exist; :meth:`close` releases those after the last goal returned."""

    idle_timeout = 10.0  # s destroy_node waits for running goals to return
    max_goals = 0  # goals run at once; more are refused (0: no limit; the subclass's limits.concurrent_goals)

    def __init__(self, node_name: str):
        super().__init__(node_name)
        self.callback_group = ReentrantCallbackGroup()  # for the action server and the subclass's clients
        self._stopping = threading.Event()
        self._active = 0  # goals running
        self._active_lock = threading.Lock()
        self._action_type = None
        self._action_server: ActionServer | None = None

    def serve(self, action_type, action_name: str, *, result_timeout: int = RESULT_TIMEOUT) -> None:
        """Start serving ``action_name``."""
        self._action_type = action_type
        self._action_server = ActionServer(
            self, action_type, action_name,
            execute_callback=self.execute_callback,
            goal_callback=self.goal_callback,
            cancel_callback=self.cancel_callback,
            callback_group=self.callback_group,
            goal_service_qos_profile=REQUEST_QUEUE,
            result_service_qos_profile=REQUEST_QUEUE,
            cancel_service_qos_profile=REQUEST_QUEUE,
            result_timeout=result_timeout,
        )
        self._alive = self.create_publisher(Empty, alive_topic(action_name), ALIVE_QOS)

    # --- callbacks ---------------------------------------------------------------------

    def goal_callback(self, _goal_request) -> GoalResponse:
        """Accept every goal: an invalid one is ended ABORTED in execute, with its reason
        (a rejection carries no message, and a lost rejection answer cannot be detected)."""
        return GoalResponse.ACCEPT

    def cancel_callback(self, _goal_handle) -> CancelResponse:
        """Accept every cancel request; the running goal notices it (:meth:`should_stop`)."""
        return CancelResponse.ACCEPT

    def execute_callback(self, goal_handle):
        """Run :meth:`execute_goal`, counted; a goal beyond :attr:`max_goals` is refused, a
        goal the shutdown interrupted is aborted."""
        with self._active_lock:
            running = self._active
            if not (self.max_goals and running >= self.max_goals):
                self._active += 1
                running = None
        if running is not None:
            return self.reject(goal_handle, RequestError(
                "limits.concurrent_goals", f"this node runs {running} goals already, the most it runs at once; "
                                           "send it again later"), field_of_goal=False)
        try:
            return self.execute_goal(goal_handle)
        except Exception:
            if self.context.ok():
                raise
            # shut down mid-goal (SIGINT/SIGTERM end the context first): nobody can be told any more;
            # abort still ends the goal's state, only publishing it fails
            try:
                goal_handle.abort()
            except Exception:
                pass
            return self._action_type.Result(success=False, message="server shut down during the goal")
        finally:
            with self._active_lock:
                self._active -= 1

    def execute_goal(self, goal_handle):
        """Run one goal to its end and return its result message (subclasses)."""
        raise NotImplementedError

    # --- ending a goal -----------------------------------------------------------------

    def should_stop(self, goal_handle) -> bool:
        """True once the goal's client asked to cancel or the node is stopping."""
        return goal_handle.is_cancel_requested or self._stopping.is_set()

    def reject(self, goal_handle, error: RequestError, field_of_goal: bool = True):
        """End an invalid goal ABORTED; the message names the goal field (or, not
        ``field_of_goal``, the node's parameter that refused it)."""
        reason = f"goal.{error}" if field_of_goal else str(error)
        self.get_logger().warning(f"rejected {self._action_type.__name__} goal: {reason}")
        goal_handle.abort()
        return self._action_type.Result(success=False, message=f"goal rejected: {reason}")

    def fail(self, goal_handle, what: str, error: Exception, **fields):
        """End a goal ABORTED whose work raised (``what``: "run failed", ...); the node lives on."""
        self.get_logger().error(f"{self._action_type.__name__} goal failed: {error!r}")
        goal_handle.abort()
        return self._action_type.Result(success=False, message=f"{what}: {error}", **fields)

    def finish(self, goal_handle, result, cancelled: bool, partial: str):
        """Put a finished goal in its terminal state and say so in ``result``: CANCELED when
        its client asked, ABORTED when the node stopped it (shutting down), SUCCEEDED
        otherwise (``result.message`` kept). ``partial`` describes what a stopped goal returns."""
        result.success = not cancelled
        if cancelled and goal_handle.is_cancel_requested:
            goal_handle.canceled()
            result.message = f"cancelled; {partial}"
        elif cancelled:
            goal_handle.abort()
            result.message = f"node shutting down; {partial}"
            self.get_logger().info(f"{self._action_type.__name__} goal aborted: the node is shutting down "
                                   "(its partial result was sent)")
        else:
            goal_handle.succeed()
        return result

    # --- stopping ----------------------------------------------------------------------

    def request_stop(self) -> None:
        """Stop taking work and end what runs (called before the executor shuts down)."""
        self._stopping.set()

    def busy(self) -> bool:
        """True while a goal runs (the wind-down spins until it returned its result)."""
        return self._active > 0

    def close(self) -> None:
        """Release the subclass's resources (no goal runs and the action server is gone)."""

    def destroy_node(self):
        """Stop running goals (they return partial results), then the action server, then
        :meth:`close`."""
        self._stopping.set()
        wait_until_idle(lambda: self._active, self.idle_timeout)
        if self._action_server is not None:
            self._action_server.destroy()
        self.close()
        return super().destroy_node()


def wait_until_idle(is_busy: Callable[[], bool], timeout: float) -> bool:
    """Poll ``is_busy()`` until it is false or ``timeout`` s passed; True when idle."""
    deadline = time.monotonic() + timeout
    while is_busy() and time.monotonic() < deadline:
        time.sleep(0.05)
    return not is_busy()
