"""GoalClient against a real action server (in-process, over DDS) that takes its time to
accept: a slow acceptance is waited for and the goal is sent once, not re-sent or adopted
early; a stop while waiting returns None and cancels the goal once it is accepted."""

from __future__ import annotations

import threading
import time

import pytest
from action_msgs.msg import GoalStatus
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from robustness_interfaces.action import MinRad
from robustness_ros.nodes.goals import GoalClient

from .nodes import Spinner, wait_for, wait_future

pytestmark = pytest.mark.ros

ACCEPT_DELAY = 3.0  # s the server's goal callback takes, as a busy server would


@pytest.fixture
def slow_server(ros_context):
    received = []
    release = threading.Event()

    def on_goal(goal):
        received.append(goal.seed)
        time.sleep(ACCEPT_DELAY)
        return GoalResponse.ACCEPT

    def execute(goal_handle):
        release.wait(30.0)
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
            return MinRad.Result(cancelled=True)
        goal_handle.succeed()
        return MinRad.Result(success=True, radius_lower=0.25)

    server_node = Node("slow_goal_server", context=ros_context)
    client_node = Node("slow_goal_client", context=ros_context)
    group = ReentrantCallbackGroup()
    server = ActionServer(server_node, MinRad, "slow_minrad", execute_callback=execute, goal_callback=on_goal,
                          cancel_callback=lambda _h: CancelResponse.ACCEPT, callback_group=group)
    client = GoalClient(client_node, MinRad, "slow_minrad", callback_group=group)
    spinner = Spinner(MultiThreadedExecutor(num_threads=6, context=ros_context))
    spinner.executor.add_node(server_node)
    spinner.executor.add_node(client_node)
    assert client.wait_for_server(timeout_sec=60.0)
    yield client, received, release
    release.set()
    spinner.stop()  # before destroying what the executor waits on
    client.destroy()
    server.destroy()
    server_node.destroy_node()
    client_node.destroy_node()


def test_a_slow_acceptance_is_waited_for_and_the_goal_sent_once(slow_server):
    client, received, release = slow_server
    t0 = time.monotonic()
    handle = client.send(MinRad.Goal(experiment="x", seed=7), attempt=0.5, step=0.25, timeout=30.0)
    assert handle.accepted and time.monotonic() - t0 >= ACCEPT_DELAY * 0.9
    assert received == [7], "the goal was sent more than once"
    release.set()
    result = wait_future(handle.get_result_async(), 15.0)
    assert result.status == GoalStatus.STATUS_SUCCEEDED and result.result.radius_lower == 0.25


def test_a_stop_while_waiting_returns_none_and_cancels_the_goal_later(slow_server):
    client, received, _ = slow_server
    # stopped once the server has the goal, which it takes ACCEPT_DELAY to accept: mid-wait
    handle = client.send(MinRad.Goal(experiment="x", seed=8), attempt=0.5, step=0.25,
                         should_stop=lambda: bool(received))
    assert handle is None and received == [8]
    # once the server accepts it, the client asks to cancel it (the server then says CANCELING)
    canceling = (GoalStatus.STATUS_CANCELING, GoalStatus.STATUS_CANCELED)
    assert wait_for(lambda: any(s in canceling for s in client._statuses.values()), 20.0), client._statuses
