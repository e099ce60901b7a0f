"""A server that is not there, stops or dies, as `robustness send` sees it, over real DDS:
without a server `send` says so and ends with one line; a server SIGKILLed mid-goal ends a
waiting `send` within seconds with one line and status 1; a server stopped (SIGTERM) mid-goal
aborts the goal with its partial result and nothing on stderr but its log; bad input is one
line, no traceback; and a goal's feedback never repeats a message."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from robustness_interfaces.action import MinRad

from ..faults import write_faulty
from .nodes import ROOT, allow_files, goal_client, node_process, send, wait_for, wait_future
from .test_client_signals import LONG_GOAL, Client

pytestmark = pytest.mark.ros

SERVER = "robustness_ros.nodes.minrad_server"


def robustness(*args, timeout=120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robustness_ros.cli", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def test_send_without_a_server_or_a_service_says_so():
    done = robustness("send", "minrad", "pendulum", "--wait", "4")
    assert done.returncode == 1, done
    lines = done.stderr.strip().splitlines()
    assert lines[0].startswith("[waiting] no minrad action server found yet (2 s; ROS_DOMAIN_ID "), lines
    assert lines[-1].startswith("robustness send minrad: error: no minrad action server found within 4 s"), lines
    assert "Traceback" not in done.stderr and not done.stdout
    done = robustness("send", "evaluate", "angle=1.0", "--wait", "2")
    assert done.returncode == 1, done
    assert done.stderr.strip() == ("robustness send evaluate: error: no service /evaluate found within 2 s "
                                   f"(ROS_DOMAIN_ID {_domain()}, ROS_AUTOMATIC_DISCOVERY_RANGE LOCALHOST); "
                                   "no Evaluate service is in the graph")


def _domain() -> str:
    import os

    return os.environ["ROS_DOMAIN_ID"]


@pytest.mark.parametrize(("args", "named"), [
    (["send", "minrad", "pendulum", "--param", "damping"], "--param 'damping': expected key=value"),
    (["send", "minrad", "pendulum", "--param", "damping=soft"], "--param damping='soft': expected a number"),
    (["send", "evaluate", "angle"], "disturbance 'angle': expected NAME=NUMBER"),
    (["send", "disturbance", "angle=nan"], "disturbance 'angle=nan': expected NAME=NUMBER"),
])
def test_bad_input_to_send_is_one_line(args, named):
    done = robustness(*args, timeout=60.0)
    assert done.returncode == 2, done
    assert done.stderr.count("\n") == 1 and named in done.stderr and "Traceback" not in done.stderr, done.stderr


def test_a_killed_server_ends_a_waiting_send_within_seconds(tmp_path):
    with node_process(SERVER, "workers:=2", f"log_directory:={tmp_path}", stderr_path=tmp_path / "server.err") as srv:
        client = Client("send", "minrad", *LONG_GOAL)
        try:
            assert wait_for(lambda: any(line.startswith("[feedback]") for line in client.lines), 90.0), client.lines
            srv.send_signal(signal.SIGKILL)
            killed = time.monotonic()
            rc, _lines, err = client.finish(timeout=60.0)
            took = time.monotonic() - killed
        finally:
            if client.proc.poll() is None:
                client.proc.kill()
    assert rc == 1 and took < 10.0, (rc, took, err)
    assert err.strip().splitlines() == ["robustness send minrad: error: the minrad action server left the graph "
                                        "during the goal (stopped or killed); its result is lost (the log it wrote "
                                        "so far is readable)"], err


def test_a_stopped_server_aborts_the_goal_with_its_partial_result(tmp_path):
    err_path = tmp_path / "server.err"
    with node_process(SERVER, "workers:=2", f"log_directory:={tmp_path}", stderr_path=err_path) as srv:
        client = Client("send", "minrad", *LONG_GOAL)
        try:
            assert wait_for(lambda: any(line.startswith("[feedback]") for line in client.lines), 90.0), client.lines
            srv.send_signal(signal.SIGTERM)
            rc, lines, err = client.finish(timeout=60.0)
            assert srv.wait(timeout=60) == 0
        finally:
            if client.proc.poll() is None:
                client.proc.kill()
    assert rc == 1 and not err, (rc, err)
    assert lines[-1].startswith("[result] node shutting down; the bracket is partial; partial result R* <= "), lines
    assert "after " in lines[-1] and lines[-1].endswith(" simulations")
    log = err_path.read_text()
    for noise in ("Traceback", "Error", "publisher is invalid", "terminate called"):
        assert noise not in log, log[-3000:]


def test_feedback_never_repeats_a_message(ros_context, tmp_path):
    """Trials slower than the feedback period: each trial's feedback goes out, and an
    iteration's feedback that says nothing new does not."""
    from robustness_ros.nodes.minrad_messages import content

    slow = str(write_faulty(tmp_path, "fail", sleep=0.25))
    with node_process(SERVER, "workers:=2", "log_mode:='off'", *allow_files(tmp_path, custom_systems=True),
                      stderr_path=tmp_path / "server.err"):
        with goal_client(ros_context, MinRad, "minrad", "test_feedback_client") as action:
            feedback = []
            _, future = send(action, MinRad.Goal(experiment=slow, samples=2, iterations=4, seed=1),
                             lambda m: feedback.append(content(m.feedback)))
            result = wait_future(future, 120.0).result
    assert result.success, result.message
    assert len(feedback) >= 5, feedback
    repeated = [a for a, b in zip(feedback, feedback[1:], strict=False) if a == b]
    assert not repeated, f"{len(repeated)} of {len(feedback)} feedback messages repeat the one before"
