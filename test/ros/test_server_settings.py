"""minrad_server started with its own settings (``trial_timeout``, the Ray backend), over
real DDS. A module of its own: no other minrad server may share the action name while these
run (a goal goes to every server of the name; test_server_faults keeps one running)."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from robustness_interfaces.action import MinRad

from ..faults import write_faulty
from .nodes import allow_files, goal_client, node_process, send, wait_for, wait_future
from .test_server_faults import SERVER, core_minrad, run_goal, workers_of

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]



def test_server_trial_timeout_turns_a_hung_trial_into_a_failure(ros_context, tmp_path):
    """With ``trial_timeout`` a trial that hangs is stopped and counted failed, the goal ends
    with the reference answer, and the worker is replaced."""
    hang = str(write_faulty(tmp_path, "hang"))
    err = tmp_path / "server.err"
    with node_process(SERVER, "workers:=2", "trial_timeout:=1.0", *allow_files(tmp_path, custom_systems=True),
                      stderr_path=err) as proc, \
            goal_client(ros_context, MinRad, "minrad", "test_timeout_client") as action:
        result = run_goal(action, MinRad.Goal(experiment=hang, samples=4, iterations=4, seed=2, log_mode="off"))
        assert result.success, result.message
        expected = core_minrad(str(write_faulty(tmp_path, "fail")), samples=4, iterations=4, seed=2)
        assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
        assert wait_for(lambda: len(workers_of(proc)) == 2, 10.0)
    assert "Traceback" not in err.read_text()


@pytest.mark.ray
def test_ray_backend_server_answers_like_the_core(ros_context, tmp_path):
    pytest.importorskip("ray")
    err = tmp_path / "server.err"
    with node_process(SERVER, "workers:=2", "backend:=ray", stderr_path=err) as proc, \
            goal_client(ros_context, MinRad, "minrad", "test_ray_client", discovery=40.0,
                        detail=lambda: err.read_text()[-2000:]) as action:
        goal = MinRad.Goal(experiment="ellipsoid", samples=6, iterations=4, seed=3, log_mode="off")
        result = run_goal(action, goal, timeout=90.0)
        assert result.success, result.message
        expected = core_minrad("ellipsoid", samples=6, iterations=4, seed=3)
        assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
        assert list(result.history) == [h.radius for h in expected.history]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    assert "terminate called" not in err.read_text()



@pytest.mark.timeout(150)
def test_an_optimisation_whose_minrad_server_dies_fails_with_the_reason(ros_context, tmp_path):
    """The minrad server is SIGKILLed mid-optimisation: the Optimize goal ends (no hang)
    with a message saying the server was unavailable, and the node lives on."""
    from robustness_interfaces.action import Optimize


    err = tmp_path / "optimizer.err"
    with node_process(SERVER, "workers:=2", stderr_path=tmp_path / "server.err") as server, \
            node_process("robustness_ros.nodes.optimizer_node", f"output_directory:={tmp_path / 'runs'}",
                         "server_timeout:=3.0", stderr_path=err) as optimizer, \
            goal_client(ros_context, Optimize, "optimize", "test_optimize_gone_client") as action:
        goal = Optimize.Goal(experiment="ellipsoid", method="cmaes", budget=8, samples=3000, iterations=30, seed=1)
        _, future = send(action, goal)
        assert wait_for(lambda: len(workers_of(server)) == 2, 30.0)
        time.sleep(2.0)  # the candidates' MinRad goals are running
        server.kill()
        server.wait()
        result = wait_future(future, 90.0).result  # no hang: an answer, with the reason
        assert not result.success and "minrad server was unavailable for 3 s" in result.message, result.message
        assert Path(result.report_path).is_dir()  # the run directory (checkpoints after each generation)
        assert optimizer.poll() is None, "the optimizer node died"
    assert "Traceback" not in err.read_text()
