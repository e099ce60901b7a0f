"""Random MinRad goals over real DDS: each is either accepted and answered like the core, or
ABORTED at once with a message naming a goal field; the server never dies. Also the
replay node given broken logs exits 2 with one line."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
from action_msgs.msg import GoalStatus
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from robustness_interfaces.action import MinRad

from .nodes import ROOT, allow_files, goal_client, node_process, send, wait_future

pytestmark = [pytest.mark.ros, pytest.mark.timeout(150)]
SERVER = "robustness_ros.nodes.minrad_server"
FIELDS = ("experiment", "parameter_values", "parameters", "samples", "iterations", "max_radius", "strategy", "seed",
          "log_mode", "log_directory")
INT32 = st.integers(-2**31, 2**31 - 1)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    import rclpy
    from rclpy.context import Context

    tmp = tmp_path_factory.mktemp("bad_goals")
    broken = tmp / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    with node_process(SERVER, "workers:=2", f"log_directory:={tmp / 'logs'}", *allow_files(tmp),
                      stderr_path=tmp / "server.err") as proc:
        context = Context()
        rclpy.init(context=context)
        try:
            with goal_client(context, MinRad, "minrad", "test_bad_goal_client") as action:
                yield action, proc, str(broken)
        finally:
            rclpy.shutdown(context=context)
    assert "Traceback" not in (tmp / "server.err").read_text()


def mostly(valid, invalid):
    """Valid values ~80 % of the time, so later fields get checked too (validation stops at the first)."""
    return st.sampled_from([True, True, True, True, False]).flatmap(
        lambda ok: st.sampled_from(valid) if ok else invalid)


goals = st.fixed_dictionaries({
    "experiment": mostly(["analytic_ball"], st.sampled_from(["", "no_such", "/nonexistent/x.yaml", "BROKEN",
                                                             "../config/analytic_ball"]) | st.text(max_size=10)),
    "samples": mostly([-1, 3, 6], st.sampled_from([0, -2]) | INT32),
    "iterations": mostly([-1, 2, 4], st.sampled_from([0, 41]) | INT32),
    "max_radius": mostly([-1.0, 0.5, 2.0], st.sampled_from([0.0, math.nan, math.inf, -math.inf]) | st.floats(width=64)),
    "strategy": mostly(["", "bisection", "adaptive"], st.sampled_from(["magic"]) | st.text(max_size=6)),
    "seed": mostly([-1, 0, 5], st.integers(-2**63, 2**63 - 1)),
    "log_mode": mostly(["", "off"], st.sampled_from(["sometimes", "OFF"]) | st.text(max_size=4)),
    "parameters": mostly([(), (("scale", 1.5),)], st.lists(st.tuples(st.sampled_from(["scale", "mass", ""]),
                                                                      st.floats(width=64)), max_size=2)),
    "extra_value": mostly([False], st.just(True)),
})


def core_result(g):
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    with SerialPool() as pool:
        return MinRadRun.from_request(
            g["experiment"], dict(g["parameters"]), log_mode="off",
            samples=None if g["samples"] == -1 else g["samples"],
            iterations=None if g["iterations"] == -1 else g["iterations"],
            max_radius=None if g["max_radius"] == -1.0 else g["max_radius"],
            strategy=g["strategy"] or None, seed=None if g["seed"] == -1 else g["seed"]).execute(pool)


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(g=goals)
def test_a_random_goal_is_answered_like_the_core_or_aborted_naming_a_field(session, g):
    action, proc, broken = session
    if g["experiment"] == "BROKEN":
        g["experiment"] = broken
    samples_ok = g["samples"] == -1 or 0 < g["samples"] <= 8
    if not samples_ok and g["samples"] > 0:
        g["samples"] = 8  # bounded work: big valid sample counts are not what this test is about
    if g["iterations"] > 6:
        g["iterations"] = 41 if g["iterations"] > 40 else 6
    names = [n for n, _ in g["parameters"]]
    values = [v for _, v in g["parameters"]] + ([1.0] if g["extra_value"] else [])
    goal = MinRad.Goal(experiment=g["experiment"], samples=g["samples"], iterations=g["iterations"],
                       max_radius=g["max_radius"], strategy=g["strategy"], seed=g["seed"], log_mode=g["log_mode"] or "off",
                       parameter_names=names, parameter_values=values)
    _, result_future = send(action, goal)
    response = wait_future(result_future, 60.0)
    result = response.result
    assert proc.poll() is None, "the server died"
    if response.status == GoalStatus.STATUS_SUCCEEDED:
        event("accepted")
        assert result.success and not g["extra_value"]
        expected = core_result(g)
        assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
        assert result.simulations == expected.simulations
        return
    assert response.status == GoalStatus.STATUS_ABORTED, response.status
    assert not result.success and result.simulations == 0
    assert result.message.startswith("goal rejected: goal."), result.message
    assert any(f"goal.{f}" in result.message for f in FIELDS), result.message
    event(f"rejected: {result.message.split(':')[1]}")


def test_replay_node_on_broken_logs_exits_2_with_one_line(tmp_path):
    cases = {"empty.mcap": b"", "text.mcap": b"hello\n", "torn.mcap": b"\x89MCAP0\r\n" + bytes(300)}
    for name, content in [*cases.items(), ("missing.mcap", None)]:
        path = tmp_path / name
        if content is not None:
            path.write_bytes(content)
        out = subprocess.run([sys.executable, "-m", "robustness_ros.nodes.replay_node", "--ros-args", "-p",
                              f"log:={path}"], cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert out.returncode == 2, (name, out.returncode, out.stderr[-1000:])
        assert "Traceback" not in out.stderr
        errors = [line for line in out.stderr.splitlines() if line.strip()]
        assert len(errors) == 1 and name in errors[0], out.stderr


@pytest.mark.parametrize("params, word", [(["workers:=0"], "workers"), (["workers:=two"], "workers"),
                                          (["log_mode:=off"], "log_mode"), (["backend:=cluster"], "backend"),
                                          (["experiment_directories:=/"], "experiment_directories"),  # not a list
                                          (["backend:=ray", "ray_address:=127.0.0.1:9"], "127.0.0.1:9")])
def test_server_with_a_bad_parameter_exits_2_with_one_line(params, word):
    args = [a for p in params for a in ("-p", p)]
    out = subprocess.run([sys.executable, "-m", SERVER, "--ros-args", *args], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2, (params, out.returncode, out.stderr[-1500:])
    assert "Traceback" not in out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip() and not line.startswith("[")]
    assert len(lines) == 1 and word in lines[0], out.stderr
