"""Client side of the project's nodes: send a MinRad or Optimize goal, a disturbance, an
Evaluate request, or echo a topic; SIGINT and SIGTERM end each cleanly (a goal is cancelled
by id first). Used by the demo and by ``robustness send`` / ``robustness echo`` (the
embedded set-up's stand-ins for ``ros2 action send_goal`` / ``ros2 topic pub`` /
``ros2 service call`` / ``ros2 topic echo``).
"""

from __future__ import annotations

import signal
import time
import uuid
from collections.abc import Callable

import rclpy
from action_msgs.srv import CancelGoal
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .goals import GoalClient, ResultRetry, ServerWatch, expired
from .runtime import StopSignals


class ClientNode:
    """A short-lived node with its own executor, spun by the calling thread only. The context
    it starts has no rclpy signal handlers (a signal must not shut ROS down under a goal
    that still has to be cancelled): the caller decides what a signal does (:class:`StopSignals`)."""

    def __init__(self, name: str):
        self._owns_context = not rclpy.ok()
        if self._owns_context:
            rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def spin_until(self, future, timeout: float):
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        return future.result() if future.done() else None

    def spin_while(self, busy: Callable[[], bool], timeout: float, step: float = 0.1) -> bool:
        """Spin while ``busy()`` is true, at most ``timeout`` s; True when it turned false."""
        deadline = time.monotonic() + timeout
        while busy() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=step)
        return not busy()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        if self._owns_context:
            rclpy.try_shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class GoalInterrupted(Exception):
    """A signal stopped a goal: it was cancelled by id. ``acknowledged`` tells whether the
    server confirmed the cancel within the bound; ``result`` is the goal's (partial) result
    message when it arrived, else None. ``goal_id`` is None when no goal was sent (no server
    had been found)."""

    def __init__(self, signum: int, goal_id: str | None, acknowledged: bool, result=None):
        self.signum, self.goal_id, self.acknowledged, self.result = signum, goal_id, acknowledged, result
        super().__init__(f"{signal.Signals(signum).name}: " + ("no goal was sent" if goal_id is None else
                         f"goal {goal_id} " + ("cancelled" if acknowledged else "cancel requested, not acknowledged")))


class ServerGone(RuntimeError):
    """The action server left the graph (stopped or killed) before the goal's result came."""


CANCEL_TIMEOUT = 10.0  # s to wait for the server to acknowledge a cancel, and again for the result
GONE_AFTER = 5.0       # s without a server in the graph that end the wait for a result (its liveliness: at once)
WAITING_EVERY = 10.0   # s between the lines that say no server was found yet


def send_goal(action_type, action: str, goal, on_feedback: Callable | None = None, *,
              discovery_timeout: float = 60.0, timeout: float = 3600.0,
              on_waiting: Callable[[float], None] | None = None):
    """Send a goal to ``action`` and wait for its result; returns the result message.

    While no server is found, ``on_waiting(seconds waited)`` is called after 2 s and then
    every :data:`WAITING_EVERY` s; none within ``discovery_timeout`` raises ``TimeoutError``.
    SIGINT or SIGTERM while waiting cancel the goal by its id, wait (at most
    :data:`CANCEL_TIMEOUT` s each) for the server to acknowledge the cancel and for the
    partial result, and raise :class:`GoalInterrupted`. A server that leaves the graph before
    the result came raises :class:`ServerGone` (its liveliness lapses within seconds, even
    when it was killed). A timeout cancels the goal too and raises ``TimeoutError``; other
    failures raise ``RuntimeError`` with a reason."""
    with StopSignals() as stop, ClientNode("robustness_goal_client") as client:
        action_client = GoalClient(client.node, action_type, action)
        try:
            if not _discover(client, action_client, stop, discovery_timeout, on_waiting):
                raise TimeoutError(f"no {action} action server found within {discovery_timeout:g} s "
                                   f"({graph_hint()}); is the server running?")
            if stop():
                raise GoalInterrupted(stop.caught, None, True)
            watch = ServerWatch(action_client, GONE_AFTER)
            feedback = (lambda msg: on_feedback(msg.feedback)) if on_feedback else None
            handle = action_client.send(goal, feedback_callback=feedback, wait=client.spin_until, timeout=timeout,
                                        should_stop=lambda: stop() or watch.gone())
            if handle is None and not stop():
                raise ServerGone(f"the {action} action server left the graph before it accepted the goal")
            if handle is None:  # a signal before the acceptance: GoalClient cancels it by id if it runs
                raise GoalInterrupted(stop.caught, "(not accepted yet)", False)
            if not handle.accepted:
                raise RuntimeError("the goal was not accepted")
            answers = []
            handle.get_result_async().add_done_callback(answers.append)
            overdue = ResultRetry(action_client)  # a lost result answer is asked for again
            deadline = time.monotonic() + timeout

            def waiting() -> bool:
                overdue.poll(handle, answers.append)
                return not answers and not stop() and not watch.gone()

            client.spin_while(waiting, timeout)
            response = answers[0].result() if answers else None
            if response is None and watch.gone() and not stop():
                raise ServerGone(f"the {action} action server left the graph during the goal (stopped or killed); "
                                 "its result is lost (the log it wrote so far is readable)")
            if response is None:  # a signal or the timeout: cancel by id, bounded waits
                goal_id = uuid.UUID(bytes=bytes(handle.goal_id.uuid)).hex
                cancel = client.spin_until(handle.cancel_goal_async(), CANCEL_TIMEOUT)
                acknowledged = cancel is not None and cancel.return_code in (CancelGoal.Response.ERROR_NONE,
                                                                             CancelGoal.Response.ERROR_GOAL_TERMINATED)
                client.spin_while(lambda: not answers, CANCEL_TIMEOUT)
                result = answers[0].result().result if answers else None
                if stop():
                    raise GoalInterrupted(stop.caught, goal_id, acknowledged, result)
                if time.monotonic() >= deadline:
                    raise TimeoutError(f"no result within {timeout:g} s; the goal was cancelled")
            if expired(response):
                raise RuntimeError("the result expired at the server before it was fetched (its result_timeout)")
            return response.result
        finally:
            action_client.destroy()


def _discover(client: ClientNode, action_client, stop, timeout: float, on_waiting) -> bool:
    """Spin until the action server is found (True), a signal came or ``timeout`` passed."""
    start = time.monotonic()
    next_line = start + 2.0
    while not action_client.server_is_ready() and not stop():
        now = time.monotonic()
        if now - start >= timeout:
            return False
        if on_waiting is not None and now >= next_line:
            on_waiting(now - start)
            next_line = now + WAITING_EVERY
        client.executor.spin_once(timeout_sec=0.1)
    return True


def graph_hint() -> str:
    """Where this client looked: its ROS domain and discovery range."""
    import os

    return (f"ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')}, "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE {os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')}")


def send_minrad_goal(goal, on_feedback: Callable | None = None, *, action: str = "minrad", **kwargs):
    """Send a ``MinRad`` goal (see :func:`send_goal`)."""
    from robustness_interfaces.action import MinRad

    return send_goal(MinRad, action, goal, on_feedback, **kwargs)


def publish_once(topic: str, message, *, wait_for_subscriber: float = 10.0) -> bool:
    """Publish ``message`` on ``topic`` once a subscriber is matched; True when one was."""
    with ClientNode("robustness_publisher") as client:
        publisher = client.node.create_publisher(type(message), topic, 10)
        deadline = time.monotonic() + wait_for_subscriber
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            client.executor.spin_once(timeout_sec=0.05)
        matched = publisher.get_subscription_count() > 0
        publisher.publish(message)
        client.executor.spin_once(timeout_sec=0.2)  # let DDS send it before the node goes
        return matched


def call_service(srv_type, name: str, request, *, timeout: float = 600.0, attempt: float = 60.0,
                 discovery_timeout: float = 10.0):
    """Call an idempotent service and return its response; raises ``TimeoutError`` (for a
    service that is not found within ``discovery_timeout`` s, naming the services of that
    type that are there).

    Right after discovery Fast DDS may drop the *response* (the server has not matched this
    client's response reader yet: "client will not receive response"), so a call that got no
    answer within ``attempt`` seconds is sent again until ``timeout``."""
    from .simulators import describe_services, evaluate_services

    with ClientNode("robustness_service_client") as client:
        cli = client.node.create_client(srv_type, name)
        if not client.spin_while(lambda: not cli.service_is_ready(), discovery_timeout):
            found = describe_services(evaluate_services(client.node)) if srv_type.__name__ == "Evaluate" else ""
            raise TimeoutError(f"no service {client.node.resolve_service_name(name)} found within "
                               f"{discovery_timeout:g} s ({graph_hint()})" + (f"; {found}" if found else ""))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            future = cli.call_async(request)
            response = client.spin_until(future, min(attempt, deadline - time.monotonic()))
            if response is not None:
                return response
            cli.remove_pending_request(future)  # given up on: no late answer, no error when the node goes
        raise TimeoutError(f"service {name} did not answer within {timeout:g} s")


def echo(topic: str, msg_type, on_message: Callable, *, count: int = 0, timeout: float = 0.0, qos=10) -> int:
    """Call ``on_message`` for messages on ``topic`` until ``count`` arrived (0 = forever),
    ``timeout`` seconds passed (0 = no limit) or SIGINT/SIGTERM came; returns how many arrived."""
    received = [0]

    def callback(msg):
        received[0] += 1
        on_message(msg)

    with StopSignals() as stop, ClientNode("robustness_echo") as client:
        client.node.create_subscription(msg_type, topic, callback, qos)
        deadline = time.monotonic() + timeout if timeout > 0 else float("inf")
        while (count == 0 or received[0] < count) and time.monotonic() < deadline and not stop():
            client.executor.spin_once(timeout_sec=0.1)
    return received[0]
