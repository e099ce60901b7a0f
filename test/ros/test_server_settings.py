"""minrad_server started with its own settings (``trial_timeout``, the Ray backend), over
real DDS. A module of its own: no other minrad server may share the action name while these
run (a goal goes to every server of the name; test_server_faults keeps one running)."""

from __future__ import annotations

import signal

import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from robustness_interfaces.action import MinRad
from robustness_ros.nodes.goals import GoalClient

from ..faults import write_faulty
from .nodes import Spinner, node_process, wait_for
from .test_server_faults import SERVER, core_minrad, run_goal, workers_of

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]



def test_server_trial_timeout_turns_a_hung_trial_into_a_failure(ros_context, tmp_path):
    """With ``trial_timeout`` a trial that hangs is stopped and counted failed, the goal ends
    with the reference answer, and the worker is replaced."""
    hang = str(write_faulty(tmp_path, "hang"))
    err = tmp_path / "server.err"
    with node_process(SERVER, "workers:=2", "trial_timeout:=1.0", stderr_path=err) as proc:
        node = Node("test_timeout_client", context=ros_context)
        action = GoalClient(node, MinRad, "minrad")
        spinner = Spinner(MultiThreadedExecutor(context=ros_context))
        spinner.executor.add_node(node)
        try:
            assert action.wait_for_server(timeout_sec=30.0)
            result = run_goal(action, MinRad.Goal(experiment=hang, samples=4, iterations=4, seed=2, log_mode="off"))
            assert result.success, result.message
            expected = core_minrad(str(write_faulty(tmp_path, "fail")), samples=4, iterations=4, seed=2)
            assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
            assert wait_for(lambda: len(workers_of(proc)) == 2, 10.0)
        finally:
            action.destroy()
            spinner.stop()
            node.destroy_node()
    assert "Traceback" not in err.read_text()


@pytest.mark.ray
def test_ray_backend_server_answers_like_the_core(ros_context, tmp_path):
    pytest.importorskip("ray")
    err = tmp_path / "server.err"
    with node_process(SERVER, "workers:=2", "backend:=ray", stderr_path=err) as proc:
        node = Node("test_ray_client", context=ros_context)
        action = GoalClient(node, MinRad, "minrad")
        spinner = Spinner(MultiThreadedExecutor(context=ros_context))
        spinner.executor.add_node(node)
        try:
            assert action.wait_for_server(timeout_sec=40.0), err.read_text()[-2000:]
            goal = MinRad.Goal(experiment="ellipsoid", samples=6, iterations=4, seed=3, log_mode="off")
            result = run_goal(action, goal, timeout=90.0)
            assert result.success, result.message
            expected = core_minrad("ellipsoid", samples=6, iterations=4, seed=3)
            assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
            assert list(result.history) == [h.radius for h in expected.history]
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=30) == 0
        finally:
            action.destroy()
            spinner.stop()
            node.destroy_node()
    assert "terminate called" not in err.read_text()

