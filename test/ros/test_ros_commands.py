"""``robustness send`` / ``robustness echo`` against real nodes over DDS."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .nodes import ROOT, node_process

pytestmark = pytest.mark.ros


def robustness(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "robustness_ros.cli", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def test_send_minrad_prints_feedback_and_the_core_result(tmp_path):
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    with node_process("robustness_ros.nodes.minrad_server", "workers:=1", f"log_directory:={tmp_path}"):
        text = robustness("send", "minrad", "ellipsoid", "--samples", "6", "--iterations", "4", "--seed", "2")
        as_json = robustness("send", "minrad", "ellipsoid", "--samples", "6", "--iterations", "4", "--seed", "2",
                             "--param", "shape=0.6", "--json")
        rejected = robustness("send", "minrad", "ellipsoid", "--samples", "0")
    with SerialPool() as pool:
        expected = MinRadRun.from_request("ellipsoid", samples=6, iterations=4, seed=2, log_mode="off").execute(pool)
        shaped = MinRadRun.from_request("ellipsoid", {"shape": 0.6}, samples=6, iterations=4, seed=2,
                                        log_mode="off").execute(pool)
    assert text.returncode == 0, text.stderr
    assert "[feedback] search iteration" in text.stdout and "[feedback] verify iteration" in text.stdout
    assert f"R* <= {expected.radius_upper:.6g}, certified: " in text.stdout
    assert f"uniform samples at |u| = {expected.radius:.6g}: the failing fraction" in text.stdout
    result = json.loads(as_json.stdout)
    assert result["success"] and result["radius_lower"] == shaped.radius and result["radius_upper"] == shaped.radius_upper
    assert rejected.returncode == 1 and "goal.samples" in rejected.stdout


def test_send_evaluate_and_echo_against_the_simulator(tmp_path):
    with node_process("robustness_ros.nodes.simulator_node", "experiment:=pendulum", "rate:=20.0",
                      stderr_path=tmp_path / "sim.err"):
        fails = robustness("send", "evaluate", "angle=2.9", "velocity=9.0")
        recovers = robustness("send", "evaluate", "angle=0.5")
        unknown = robustness("send", "evaluate", "nope=1.0")
        echoed = robustness("echo", "joint_states", "--count", "3", "--timeout", "30")
    assert fails.returncode == 0 and fails.stdout.startswith("failed (over_the_top)"), fails.stdout + fails.stderr
    assert recovers.returncode == 0 and recovers.stdout.startswith("recovered"), recovers.stdout
    assert unknown.returncode == 1 and "nope" in unknown.stdout
    assert echoed.returncode == 0 and echoed.stdout.count("JointState(") == 3


def test_send_rejects_malformed_values_without_ros():
    bad = robustness("send", "disturbance", "push_x=abc")
    assert bad.returncode == 2 and "push_x=abc" in bad.stderr and "Traceback" not in bad.stderr
