"""minrad_server over real DDS: results equal the core's, bad goals are rejected with the
field named, cancel is prompt, concurrent goals are correct, shutdown is clean."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest
from action_msgs.msg import GoalStatus
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from robustness_interfaces.action import MinRad
from robustness_ros.nodes.goals import GoalClient

from .nodes import (
    Spinner,
    alive,
    allow_files,
    children_of,
    go_idle,
    goal_client,
    node_process,
    pool_workers,
    send,
    wait_for,
    wait_future,
)

pytestmark = pytest.mark.ros

EXPERIMENT = "pendulum"
SERVER = "robustness_ros.nodes.minrad_server"


def core_minrad(**request):
    """The same request answered by the core directly, without ROS."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    with SerialPool() as pool:
        return MinRadRun.from_request(EXPERIMENT, log_mode="off", **request).execute(pool)


@pytest.fixture
def server(tmp_path):
    with node_process(SERVER, "workers:=2", f"log_directory:={tmp_path / 'logs'}", *allow_files(tmp_path),
                      stderr_path=tmp_path / "server.err") as proc:
        yield proc


@pytest.fixture
def client(ros_context, server):
    with goal_client(ros_context, MinRad, "minrad", "test_minrad_client") as action:
        yield action


def test_goal_matches_core_and_reports_every_iteration(client):
    feedback = []
    goal = MinRad.Goal(experiment=EXPERIMENT, samples=6, iterations=5, seed=11, log_mode="trials",
                       strategy="bisection")
    _, result_future = send(client, goal, feedback=lambda m: feedback.append(m.feedback))
    response = wait_future(result_future, 120.0)
    result = response.result
    assert result.success, result.message
    expected = core_minrad(samples=6, iterations=5, seed=11, strategy="bisection")
    assert result.radius_lower == pytest.approx(expected.radius, abs=0)
    assert result.radius_upper == pytest.approx(expected.radius_upper, abs=0)
    assert list(result.history) == [h.radius for h in expected.history]
    assert result.simulations == expected.simulations
    assert result.resolution == pytest.approx(2.0 ** -5 * expected.history[0].radius)
    assert {f.iteration for f in feedback} == set(range(5)), "feedback missing for some iteration"
    assert result.log_path.endswith(".mcap")


def test_default_goal_reports_both_ends_as_the_core_does(client):
    """The default (critical) strategy: the certified upper end with its disturbance, the
    statistical lower end, p(r), all equal to the core's answer for the same request."""
    feedback = []
    goal = MinRad.Goal(experiment=EXPERIMENT, samples=6, iterations=5, seed=3, log_mode="off")
    _, result_future = send(client, goal, feedback=lambda m: feedback.append(m.feedback))
    result = wait_future(result_future, 120.0).result
    assert result.success, result.message
    expected = core_minrad(samples=6, iterations=5, seed=3)
    assert result.strategy == expected.strategy == "critical"
    assert result.certified and expected.certified
    assert result.radius_upper == expected.radius_upper and result.radius_lower == expected.radius
    assert list(result.closest_failure) == list(expected.closest_failure)
    assert list(result.critical_direction) == pytest.approx(list(expected.critical_direction), abs=0)
    assert result.lower_samples == expected.lower_samples and result.simulations == expected.simulations
    assert list(result.profile_samples) == [r.samples for r in expected.profile]
    assert list(result.history_phase) == [h.phase for h in expected.history]
    assert {"search", "verify"} <= {f.phase for f in feedback}


def test_a_bad_system_option_is_refused_before_a_log_exists(client, tmp_path):
    """The whole experiment, the system's own options included, is checked when the goal
    arrives: nothing is simulated and no log file is created for it."""
    import yaml

    from robustness_ros.core.model.experiment import load_experiment

    doc = load_experiment("laikago_push").raw
    doc["system"]["settings"]["max_force"] = -5.0  # a laikago option (not a generic field)
    path = tmp_path / "bad_option.yaml"
    path.write_text(yaml.safe_dump(doc))
    logs = tmp_path / "logs"
    before = set(logs.glob("*.mcap")) if logs.exists() else set()
    goal = MinRad.Goal(experiment=str(path), samples=4, iterations=2, log_mode="all")
    _, result_future = send(client, goal)
    result = wait_future(result_future, 60.0).result
    assert not result.success and result.simulations == 0
    assert "goal rejected: goal.experiment:" in result.message and "system.settings.max_force" in result.message
    assert not result.log_path
    assert (set(logs.glob("*.mcap")) if logs.exists() else set()) == before


def test_a_wrong_attractor_reaches_the_action_result(client, tmp_path):
    import yaml

    from robustness_ros.core.model.experiment import load_experiment

    doc = load_experiment(EXPERIMENT).raw
    doc["attractor"]["expected"] = [0.5, 0.0]  # the pendulum hangs at 0: not what this file expects
    path = tmp_path / "wrong_attractor.yaml"
    path.write_text(yaml.safe_dump(doc))
    goal = MinRad.Goal(experiment=str(path), samples=4, iterations=2, seed=1, log_mode="off")
    _, result_future = send(client, goal)
    result = wait_future(result_future, 120.0).result
    assert result.success, result.message
    (warning,) = result.attractor_warnings
    assert "not the expected one" in warning and warning in list(result.warnings)


def test_a_goal_design_value_against_an_explicit_setting_is_rejected_naming_both(client, tmp_path):
    """A file whose system.settings.damping differs from parameters.damping.default fixes
    damping (core/model/design.py); a goal asking for another damping gets one error."""
    import yaml

    from robustness_ros.core.model.experiment import load_experiment

    doc = load_experiment(EXPERIMENT).raw
    doc["system"]["settings"]["damping"] = 2.0
    path = tmp_path / "explicit_damping.yaml"
    path.write_text(yaml.safe_dump(doc))
    goal = MinRad.Goal(experiment=str(path), parameter_names=["damping"], parameter_values=[1.0], log_mode="off")
    _, result_future = send(client, goal)
    response = wait_future(result_future, 30.0)
    assert not response.result.success and response.result.simulations == 0
    assert "parameters: damping = 1.0 conflicts with system.settings.damping = 2" in response.result.message
    assert "parameters.damping" in response.result.message


@pytest.mark.parametrize("goal, field", [
    (MinRad.Goal(experiment="no_such_experiment"), "goal.experiment"),
    (MinRad.Goal(experiment=EXPERIMENT, samples=0), "goal.samples"),
    (MinRad.Goal(experiment=EXPERIMENT, iterations=0), "goal.iterations"),
    (MinRad.Goal(experiment=EXPERIMENT, max_radius=0.0), "goal.max_radius"),
    (MinRad.Goal(experiment=EXPERIMENT, parameter_names=["no_such_parameter"], parameter_values=[1.0]),
     "no_such_parameter"),
    (MinRad.Goal(experiment=EXPERIMENT, parameter_names=["damping"], parameter_values=[1e9]), "damping"),
    (MinRad.Goal(experiment=EXPERIMENT, strategy="no_such_strategy"), "goal.strategy"),
    (MinRad.Goal(experiment=EXPERIMENT, log_mode="sometimes"), "goal.log_mode"),
])
def test_invalid_goal_is_rejected_with_its_reason(client, goal, field):
    _, result_future = send(client, goal)
    response = wait_future(result_future, 30.0)
    assert not response.result.success
    assert field in response.result.message
    assert response.result.simulations == 0


def test_cancel_is_prompt_and_leaves_no_busy_worker(client, server):
    feedback = []
    goal = MinRad.Goal(experiment=EXPERIMENT, samples=400, iterations=30, seed=1, log_mode="off")
    handle, result_future = send(client, goal, feedback=lambda m: feedback.append(m.feedback))
    assert wait_for(lambda: feedback, 60.0), "no feedback before cancelling"
    # the goal would run for many minutes: a result within a generous 30 s means it was cancelled
    # (how promptly is bench/bench_pool.py --cancel's to measure, not a busy machine's to decide)
    wait_future(handle.cancel_goal_async(), 30.0)
    response = wait_future(result_future, 30.0)
    assert response.result.cancelled
    assert response.result.radius_lower <= response.result.radius_upper
    # the shared pool keeps exactly its workers, and they go idle (no CPU burn after cancel)
    workers = children_of(server.pid)
    assert len(workers) <= 3  # 2 workers (+ the multiprocessing resource tracker)

    assert go_idle(workers), "workers still busy 30 s after the goal was cancelled"


def test_two_concurrent_goals_both_correct(client):
    goals = [MinRad.Goal(experiment=EXPERIMENT, samples=5, iterations=4, seed=s, log_mode="off") for s in (2, 3)]
    futures = [send(client, g)[1] for g in goals]
    results = [wait_future(f, 180.0).result for f in futures]
    for seed, result in zip((2, 3), results, strict=True):
        assert result.success, result.message
        expected = core_minrad(samples=5, iterations=4, seed=seed)
        assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)


def test_a_lost_acceptance_is_adopted_not_sent_again(client):
    """Fast DDS can drop a goal response right after discovery (the goal itself arrived and
    runs). The loss cannot be caused on demand, so every answer is ignored here: the client
    finds the goal on the server's status topic, adopts it (no second goal is sent), gets
    its feedback, and the answer equals the core's."""
    from robustness_ros.nodes.goals import wait_event

    answers = []

    def answers_lost(future, timeout):
        answer = wait_event(future, timeout)
        if answer is not None:
            answers.append(answer)
            time.sleep(0.2)
        return None

    feedback_ids = []
    goal = MinRad.Goal(experiment=EXPERIMENT, samples=6, iterations=5, seed=11, log_mode="off")
    handle = client.send(goal, wait=answers_lost, attempt=2.0, timeout=60.0,
                         feedback_callback=lambda m: feedback_ids.append(bytes(m.goal_id.uuid)))
    real = answers[0]  # what the server did answer
    assert real.accepted and handle.accepted and bytes(real.goal_id.uuid) == bytes(handle.goal_id.uuid)
    result = wait_future(handle.get_result_async(), 120.0).result
    assert result.success, result.message
    expected = core_minrad(samples=6, iterations=5, seed=11)
    assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
    assert set(feedback_ids) == {bytes(handle.goal_id.uuid)}
    assert client.goal_status(handle.goal_id) == GoalStatus.STATUS_SUCCEEDED


def test_a_lost_result_is_asked_for_again_once_the_goal_ended(client):
    """As if the result answer had been lost: nobody asks for the result up front; the
    status topic says the goal ended, and ResultRetry asks for it after its grace period."""
    from robustness_ros.nodes.goals import ResultRetry

    handle = client.send(MinRad.Goal(experiment=EXPERIMENT, samples=6, iterations=5, seed=11, log_mode="off"),
                         timeout=60.0)
    assert handle.accepted
    overdue = ResultRetry(client, grace=0.5)
    answers = []
    deadline = time.monotonic() + 120.0
    while not answers and time.monotonic() < deadline:
        overdue.poll(handle, answers.append)
        time.sleep(0.05)
    assert answers, "no result"
    assert overdue.requests >= 1
    result = answers[0].result().result
    expected = core_minrad(samples=6, iterations=5, seed=11)
    assert result.success and (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_shuts_down_cleanly(ros_context, tmp_path, sig):
    err = tmp_path / "server.err"
    with node_process(SERVER, "workers:=2", stderr_path=err) as proc:
        node = Node("test_shutdown_client", context=ros_context)
        action = GoalClient(node, MinRad, "minrad")
        try:
            assert action.wait_for_server(timeout_sec=30.0)
            assert wait_for(lambda: len(pool_workers(proc.pid)) >= 2, 60.0), "pool workers did not start"
            workers = children_of(proc.pid)
            proc.send_signal(sig)
            try:
                code = proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGUSR1)  # the node dumps every thread's stack (faulthandler)
                time.sleep(1.0)
                pytest.fail(f"no exit 60 s after {sig.name}; stacks:\n{err.read_text()[-6000:]}")
            assert code == 0, f"exit {code} after {sig.name}; stderr:\n{err.read_text()[-4000:]}"
        finally:
            action.destroy()
            node.destroy_node()
    assert wait_for(lambda: not any(alive(p) for p in workers), 30.0), "worker processes left behind"
    assert "terminate called" not in err.read_text()


def test_parameter_file_configures_the_server(ros_context, tmp_path):
    """The shipped parameter file loads (--params-file) and sets the pool size."""
    import subprocess
    import sys

    from .nodes import ROOT

    params = tmp_path / "server.yaml"
    params.write_text((ROOT / "config" / "ros" / "minrad_server.yaml").read_text().replace("workers: 2", "workers: 1"))
    proc = subprocess.Popen([sys.executable, "-m", SERVER, "--ros-args", "--params-file", str(params)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        node = Node("test_params_client", context=ros_context)
        action = GoalClient(node, MinRad, "minrad")
        assert action.wait_for_server(timeout_sec=30.0)
        assert wait_for(lambda: len(children_of(proc.pid)) >= 1, 20.0)
        time.sleep(1.0)
        workers = pool_workers(proc.pid)
        assert len(workers) == 1, f"expected the 1 worker of the parameter file, found {len(workers)}"
        action.destroy()
        node.destroy_node()
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0


def test_ctrl_c_to_the_process_group_is_clean(ros_context, tmp_path):
    """Ctrl-C in a terminal signals the server *and* its workers; all end quietly, exit 0."""
    import os
    import subprocess
    import sys

    from .nodes import ROOT

    err = tmp_path / "server.err"
    with open(err, "w") as stderr:
        proc = subprocess.Popen([sys.executable, "-m", SERVER, "--ros-args", "-p", "workers:=2"], cwd=ROOT,
                                stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        node = Node("test_ctrl_c_client", context=ros_context)
        action = GoalClient(node, MinRad, "minrad")
        spinner = Spinner(MultiThreadedExecutor(context=ros_context))
        spinner.executor.add_node(node)
        assert action.wait_for_server(timeout_sec=30.0)
        feedback = []
        handle, _ = send(action, MinRad.Goal(experiment=EXPERIMENT, samples=400, iterations=30, log_mode="off"),
                         feedback=lambda m: feedback.append(m))
        assert wait_for(lambda: feedback and len(pool_workers(proc.pid)) >= 2, 60.0), "the goal is not running"
        workers = children_of(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=60) == 0
        spinner.stop()
        action.destroy()
        node.destroy_node()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert wait_for(lambda: not any(alive(p) for p in workers), 10.0), "worker processes left behind"
    text = err.read_text()
    assert "Traceback" not in text and "terminate called" not in text, text[-3000:]


def test_a_goal_with_two_workers_runs_ray_points_ahead(client, tmp_path):
    """The server's pool of two workers: ray points run ahead on the idle one (a regression: the
    server's run once never looked ahead), and the answer is the core's serial one."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun
    from robustness_ros.core.model.experiment import load_experiment

    from ..core.test_lookahead import SLOW_BALL, ahead_trials

    path = tmp_path / "slow_ball.yaml"
    path.write_text(load_experiment("analytic_ball", SLOW_BALL).to_yaml())
    _, result_future = send(client, MinRad.Goal(experiment=str(path), log_mode="trials"))
    result = wait_future(result_future, 600.0).result
    assert result.success, result.message
    assert ahead_trials(result.log_path) > 0
    with SerialPool() as pool:
        expected = MinRadRun.from_request(str(path), log_mode="off").execute(pool)
    assert (result.radius_lower, result.radius_upper, result.simulations) == \
        (expected.radius, expected.radius_upper, expected.simulations)


def test_a_bad_minrad_default_in_the_experiment_file_is_refused_naming_it(client, tmp_path):
    """An experiment whose own minrad section is invalid (minrad.strategy: foo) is refused
    when the goal arrives, the message naming the file's field, not ended by an exception."""
    import yaml

    from robustness_ros.core.model.experiment import load_experiment

    doc = load_experiment(EXPERIMENT).raw
    doc["minrad"]["strategy"] = "foo"
    path = tmp_path / "bad_default.yaml"
    path.write_text(yaml.safe_dump(doc))
    _, result_future = send(client, MinRad.Goal(experiment=str(path)))
    result = wait_future(result_future, 60.0).result
    assert not result.success and result.simulations == 0
    assert "goal rejected: goal.experiment:" in result.message and "minrad.strategy" in result.message
