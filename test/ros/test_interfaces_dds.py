"""The project's interfaces import and round-trip over real DDS between two real nodes."""

import threading

import pytest
from rclpy.action import ActionClient, ActionServer
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node

from robustness_interfaces.action import MinRad, Optimize
from robustness_interfaces.msg import IterationRecord, RunInfo, SimulatorStatus, TrialOutcome
from robustness_interfaces.srv import Evaluate

from .conftest import spin_until

pytestmark = pytest.mark.ros


def test_every_interface_constructs_with_documented_fields():
    goal = MinRad.Goal(experiment="pendulum", samples=8, iterations=5, max_radius=1.0, seed=3)
    assert (goal.experiment, goal.samples, goal.seed) == ("pendulum", 8, 3)
    result = MinRad.Result(radius_lower=0.25, radius_upper=0.5, history=[1.0, 0.5, 0.25])
    assert list(result.history) == [1.0, 0.5, 0.25]
    assert hasattr(MinRad.Feedback(), "samples_done")
    assert hasattr(Optimize.Goal(), "budget") and hasattr(Optimize.Result(), "best_parameters")
    assert list(Evaluate.Request().disturbance.values) == [] and hasattr(Evaluate.Response(), "outcome")
    assert SimulatorStatus.FAILED == 4
    for cls in (IterationRecord, RunInfo, TrialOutcome):
        cls()


def test_topic_round_trip_between_two_nodes(ros_context):
    sender = Node("iface_sender", context=ros_context)
    receiver = Node("iface_receiver", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(sender)
    executor.add_node(receiver)
    received: list[TrialOutcome] = []
    receiver.create_subscription(TrialOutcome, "trial_outcome", received.append, 10)
    publisher = sender.create_publisher(TrialOutcome, "trial_outcome", 10)
    msg = TrialOutcome(trial_id=7, iteration=2, radius=0.5, names=["push_x", "push_y"],
                       normalized=[0.3, -0.4], physical=[60.0, -80.0], recovered=False, reason="base_height")

    def publish_and_check():
        publisher.publish(msg)
        return bool(received)

    try:
        assert spin_until(executor, publish_and_check, timeout=60.0), "no message crossed DDS"
        got = received[0]
        assert (got.trial_id, got.iteration, got.reason, got.recovered) == (7, 2, "base_height", False)
        assert list(got.physical) == [60.0, -80.0] and list(got.names) == ["push_x", "push_y"]
    finally:
        executor.shutdown()
        sender.destroy_node()
        receiver.destroy_node()


def test_action_round_trip_with_feedback(ros_context):
    """A MinRad goal, its feedback and its result cross DDS between two nodes."""
    server_node = Node("iface_action_server", context=ros_context)
    client_node = Node("iface_action_client", context=ros_context)

    def execute(goal_handle):
        for i in range(3):
            goal_handle.publish_feedback(MinRad.Feedback(iteration=i, iterations=3, radius=1.0 / 2**i))
        goal_handle.succeed()
        return MinRad.Result(success=True, radius_lower=goal_handle.request.max_radius / 4,
                             history=[1.0, 0.5, 0.25], dimension_names=["a"])

    server = ActionServer(server_node, MinRad, "iface_minrad", execute_callback=execute,
                          callback_group=ReentrantCallbackGroup())
    client = ActionClient(client_node, MinRad, "iface_minrad")
    executor = MultiThreadedExecutor(context=ros_context)
    executor.add_node(server_node)
    executor.add_node(client_node)
    spinner = threading.Thread(target=executor.spin, daemon=False)
    spinner.start()
    feedback = []
    try:
        assert client.wait_for_server(timeout_sec=60.0), "action server not discovered"
        send = client.send_goal_async(MinRad.Goal(experiment="x", max_radius=2.0),
                                      feedback_callback=lambda fb: feedback.append(fb.feedback.iteration))
        event = threading.Event()
        send.add_done_callback(lambda _: event.set())
        assert event.wait(15.0) and send.result().accepted
        result_future = send.result().get_result_async()
        done = threading.Event()
        result_future.add_done_callback(lambda _: done.set())
        assert done.wait(15.0)
        result = result_future.result().result
        assert result.success and result.radius_lower == 0.5
        assert list(result.history) == [1.0, 0.5, 0.25]
        assert feedback == [0, 1, 2]
    finally:
        executor.shutdown()  # before destroying what the executor waits on
        spinner.join(timeout=10)
        client.destroy()
        server.destroy()
        server_node.destroy_node()
        client_node.destroy_node()
