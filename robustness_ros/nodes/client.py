"""Client side of the project's nodes: send a MinRad goal, a disturbance, an Evaluate request,
or echo a topic. Used by the demo and by ``robustness send`` / ``robustness echo`` (the
embedded set-up's stand-ins for ``ros2 action send_goal`` / ``ros2 topic pub`` /
``ros2 service call`` / ``ros2 topic echo``).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from .goals import GoalClient, ResultRetry, expired


class ClientNode:
    """A short-lived node with its own executor, spun by the calling thread only."""

    def __init__(self, name: str):
        self._owns_context = not rclpy.ok()
        if self._owns_context:
            rclpy.init()
        self.node = Node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def spin_until(self, future, timeout: float):
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        return future.result() if future.done() else None

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        if self._owns_context:
            rclpy.try_shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def send_minrad_goal(goal, on_feedback: Callable | None = None, *, action: str = "minrad",
                     discovery_timeout: float = 60.0, timeout: float = 3600.0):
    """Send a ``MinRad`` goal and wait for its result (cancelling it on timeout or Ctrl-C).
    Returns the result message; raises ``TimeoutError`` / ``RuntimeError`` with a reason."""
    from robustness_interfaces.action import MinRad

    with ClientNode("robustness_minrad_client") as client:
        action_client = GoalClient(client.node, MinRad, action)
        try:
            if not action_client.wait_for_server(timeout_sec=discovery_timeout):
                raise TimeoutError(f"no {action} action server found over DDS within {discovery_timeout:g} s")
            feedback = (lambda msg: on_feedback(msg.feedback)) if on_feedback else None
            handle = action_client.send(goal, feedback_callback=feedback, wait=client.spin_until, timeout=timeout)
            if not handle.accepted:
                raise RuntimeError("the goal was not accepted")
            answers = []
            handle.get_result_async().add_done_callback(answers.append)
            overdue = ResultRetry(action_client)  # a lost result answer is asked for again
            deadline = time.monotonic() + timeout
            try:
                while not answers and time.monotonic() < deadline:
                    client.executor.spin_once(timeout_sec=0.1)
                    overdue.poll(handle, answers.append)
            except KeyboardInterrupt:
                pass
            response = answers[0].result() if answers else None
            if response is None:
                client.spin_until(handle.cancel_goal_async(), 10.0)
                response = client.spin_until(handle.get_result_async(), 10.0)
                if response is None:
                    raise TimeoutError(f"no result within {timeout:g} s; the goal was cancelled")
            if expired(response):
                raise RuntimeError("the result expired at the server before it was fetched (its result_timeout)")
            return response.result
        finally:
            action_client.destroy()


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


def call_service(srv_type, name: str, request, *, timeout: float = 600.0, attempt: float = 60.0):
    """Call an idempotent service and return its response; raises ``TimeoutError``.

    Right after discovery Fast DDS may drop the *response* (the server has not matched this
    client's response reader yet: "client will not receive response"), so a call that got no
    answer within ``attempt`` seconds is sent again until ``timeout``."""
    with ClientNode("robustness_service_client") as client:
        cli = client.node.create_client(srv_type, name)
        if not cli.wait_for_service(timeout_sec=30.0):
            raise TimeoutError(f"service {name} not found over DDS within 30 s")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            future = cli.call_async(request)
            response = client.spin_until(future, min(attempt, deadline - time.monotonic()))
            if response is not None:
                return response
            cli.remove_pending_request(future)  # given up on: no late answer, no error when the node goes
        raise TimeoutError(f"service {name} did not answer within {timeout:g} s")


def echo(topic: str, msg_type, on_message: Callable, *, count: int = 0, timeout: float = 0.0) -> int:
    """Call ``on_message`` for messages on ``topic`` until ``count`` arrived (0 = forever) or
    ``timeout`` seconds passed (0 = no limit); returns how many arrived."""
    received = [0]

    def callback(msg):
        received[0] += 1
        on_message(msg)

    with ClientNode("robustness_echo") as client:
        client.node.create_subscription(msg_type, topic, callback, 10)
        deadline = time.monotonic() + timeout if timeout > 0 else float("inf")
        try:
            while (count == 0 or received[0] < count) and time.monotonic() < deadline:
                client.executor.spin_once(timeout_sec=0.1)
        except KeyboardInterrupt:
            pass
    return received[0]
