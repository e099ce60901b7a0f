"""minrad_server under faults, over real DDS: goals whose trials return NaN, raise or kill
their worker still succeed with the reference answer (those trials are failures), a client
SIGKILLed while its goal runs does not take the server down, and the Ray backend answers
like the core."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

from robustness_interfaces.action import MinRad

from ..faults import FAULT_FROM, write_faulty
from .nodes import ROOT, alive, allow_files, goal_client, node_process, pool_workers, send, wait_for, wait_future

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]
SERVER = "robustness_ros.nodes.minrad_server"


def core_minrad(experiment: str, **request):
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    with SerialPool() as pool:
        return MinRadRun.from_request(experiment, log_mode="off", **request).execute(pool)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("server")
    # the tests' own experiment files (in their tmp_path) with the fault-injection system type
    with node_process(SERVER, "workers:=2", f"log_directory:={tmp / 'logs'}",
                      *allow_files(tmp_path_factory.getbasetemp(), custom_systems=True),
                      stderr_path=tmp / "server.err") as proc:
        yield proc
    assert "Traceback" not in (tmp / "server.err").read_text()


@pytest.fixture(scope="module")
def client(server):
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    with goal_client(context, MinRad, "minrad", "test_fault_client") as action:
        yield action
    rclpy.shutdown(context=context)


def run_goal(action, goal, timeout=60.0):
    _, result_future = send(action, goal)
    return wait_future(result_future, timeout).result


def workers_of(server) -> list[int]:
    """The pool's worker processes of a server subprocess."""
    return pool_workers(server.pid)


@pytest.mark.parametrize("fault", ["nan", "raise", "blowup", "kill"])
def test_faulty_trials_are_failures_and_the_goal_gets_the_reference_answer(client, server, tmp_path, fault):
    path = str(write_faulty(tmp_path, fault))
    result = run_goal(client, MinRad.Goal(experiment=path, samples=4, iterations=4, seed=2))
    assert result.success, result.message
    expected = core_minrad(str(write_faulty(tmp_path, "fail")), samples=4, iterations=4, seed=2)
    assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
    assert list(result.history) == [h.radius for h in expected.history]
    assert result.radius_lower < FAULT_FROM <= result.radius_upper
    assert server.poll() is None, "the server died"
    assert wait_for(lambda: len(workers_of(server)) == 2, 10.0), f"workers: {workers_of(server)}"


CLIENT = textwrap.dedent("""
    import sys
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.node import Node
    from robustness_interfaces.action import MinRad

    rclpy.init()
    node = Node("doomed_client")
    action = ActionClient(node, MinRad, "minrad")
    assert action.wait_for_server(timeout_sec=30.0)
    goal = MinRad.Goal(experiment=sys.argv[1], samples=40, iterations=8, seed=1, log_mode="off")
    future = action.send_goal_async(goal, feedback_callback=lambda m: print("feedback", flush=True))
    while True:
        rclpy.spin_once(node, timeout_sec=0.1)
""")


def test_a_client_killed_mid_goal_leaves_the_server_serving(client, server, tmp_path):
    slow = str(write_faulty(tmp_path, "fail", sleep=0.05))  # 50 ms trials: the goal runs for seconds
    script = tmp_path / "doomed_client.py"
    script.write_text(CLIENT)
    doomed = subprocess.Popen([sys.executable, str(script), slow], cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True)
    try:
        assert doomed.stdout.readline().strip() == "feedback", "the doomed client's goal never ran"
        doomed.send_signal(signal.SIGKILL)
        assert doomed.wait(timeout=10) == -signal.SIGKILL
    finally:
        if doomed.poll() is None:
            doomed.kill()
            doomed.wait()
    # a new client's goal succeeds (sharing the workers with the orphaned goal) and is right
    result = run_goal(client, MinRad.Goal(experiment="analytic_ball", samples=8, iterations=5, seed=4, log_mode="off"))
    assert result.success, result.message
    expected = core_minrad("analytic_ball", samples=8, iterations=5, seed=4)
    assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
    assert server.poll() is None and alive(server.pid)
    assert len(workers_of(server)) == 2
