"""Ctrl-C (SIGINT to the process group, as a terminal sends it) and SIGTERM on the package's
own clients: `robustness send minrad|optimize` cancels its goal by id, waits for the cancel
to be acknowledged, prints one line and exits 130, and the server ends the goal CANCELED with
no worker left busy; `robustness echo` exits 0."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading

import pytest
from action_msgs.msg import GoalStatus, GoalStatusArray
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_action_status_default

from .nodes import ROOT, Spinner, go_idle, node_process, pool_workers, wait_for

pytestmark = pytest.mark.ros

SERVER = "robustness_ros.nodes.minrad_server"
LONG_GOAL = ["pendulum", "--samples", "400", "--iterations", "30", "--seed", "1", "--log-mode", "off"]


class Statuses:
    """The goal statuses an action server publishes, by goal id (hex)."""

    def __init__(self, context, *actions):
        self.node = Node("test_client_signals_status", context=context)
        self.by_action: dict[str, dict[str, int]] = {a: {} for a in actions}
        for action in actions:
            self.node.create_subscription(GoalStatusArray, f"{action}/_action/status",
                                          lambda m, a=action: self._on(a, m), qos_profile_action_status_default)
        self.spinner = Spinner(MultiThreadedExecutor(context=context))
        self.spinner.executor.add_node(self.node)

    def _on(self, action, msg):
        for s in msg.status_list:
            self.by_action[action][bytes(s.goal_info.goal_id.uuid).hex()] = s.status

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()


class Client:
    """`robustness ...` in a session (process group) of its own, stdout collected line by line."""

    def __init__(self, *args):
        self.proc = subprocess.Popen([sys.executable, "-m", "robustness_ros.cli", *args], cwd=ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def finish(self, timeout=40.0):
        rc = self.proc.wait(timeout=timeout)
        self._reader.join(5.0)
        return rc, self.lines, self.proc.stderr.read()


def interrupted_goal(lines, signame):
    """The goal id from the one line an interrupted send prints (the last line)."""
    match = re.fullmatch(rf"\[interrupted\] {signame}: goal ([0-9a-f]{{32}}) cancelled \(the server acknowledged\).*",
                         lines[-1])
    assert match, lines[-3:]
    return match.group(1)


def assert_idle(pid):
    workers = pool_workers(pid)
    assert workers, "the server has no pool workers"
    assert go_idle(workers), "workers still busy 30 s after the goal was cancelled"


@pytest.fixture
def server(tmp_path):
    with node_process(SERVER, "workers:=2", f"log_directory:={tmp_path}", stderr_path=tmp_path / "server.err") as p:
        yield p


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_send_minrad_cancels_its_goal_on_a_signal(ros_context, server, sig):
    statuses = Statuses(ros_context, "minrad")
    try:
        client = Client("send", "minrad", *LONG_GOAL)
        assert wait_for(lambda: any(line.startswith("[feedback]") for line in client.lines), 90.0), client.lines
        if sig == "SIGINT":
            os.killpg(client.proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        else:
            client.proc.send_signal(signal.SIGTERM)
        rc, lines, err = client.finish(timeout=60.0)  # a client that does not stop times out here
        assert rc == 130, (rc, lines[-3:], err[-2000:])
        assert "Traceback" not in err and "Exception" not in err, err
        assert sum(line.startswith("[interrupted]") for line in lines) == 1
        goal = interrupted_goal(lines, sig)
        assert "partial result R* <= " in lines[-1] and "(certified)" in lines[-1]
        assert wait_for(lambda: statuses.by_action["minrad"].get(goal) == GoalStatus.STATUS_CANCELED, 30.0), \
            statuses.by_action
        assert_idle(server.pid)
    finally:
        statuses.close()


def test_send_optimize_cancels_its_goal_and_the_minrad_goals_on_ctrl_c(ros_context, server, tmp_path):
    statuses = Statuses(ros_context, "minrad", "optimize")
    try:
        with node_process("robustness_ros.nodes.optimizer_node", f"output_directory:={tmp_path / 'runs'}",
                          "log_mode:=trials", stderr_path=tmp_path / "optimizer.err"):
            client = Client("send", "optimize", "pendulum", "--method", "cmaes", "--budget", "40", "--samples", "400",
                            "--iterations", "30", "--seed", "2")
            executing = lambda: GoalStatus.STATUS_EXECUTING in statuses.by_action["minrad"].values()  # noqa: E731
            assert wait_for(executing, 90.0), "the optimizer's MinRad goals never ran"
            os.killpg(client.proc.pid, signal.SIGINT)
            rc, lines, err = client.finish()
            assert rc == 130, (rc, lines[-3:], err[-2000:])
            assert "Traceback" not in err, err
            goal = interrupted_goal(lines, "SIGINT")
            assert wait_for(lambda: statuses.by_action["optimize"].get(goal) == GoalStatus.STATUS_CANCELED, 20.0)
            ended = (GoalStatus.STATUS_CANCELED, GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_ABORTED)
            assert wait_for(lambda: all(s in ended for s in statuses.by_action["minrad"].values()), 20.0), \
                statuses.by_action["minrad"]
            assert_idle(server.pid)
    finally:
        statuses.close()


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_echo_ends_with_status_0_on_a_signal(tmp_path, sig):
    with node_process("robustness_ros.nodes.simulator_node", "experiment:=pendulum", "rate:=20.0",
                      stderr_path=tmp_path / "sim.err"):
        client = Client("echo", "joint_states")
        assert wait_for(lambda: any("JointState(" in line for line in client.lines), 60.0)
        os.killpg(client.proc.pid, getattr(signal, sig))
        rc, _, err = client.finish(20.0)
    assert rc == 0 and "Traceback" not in err and "Exception" not in err, (rc, err[-2000:])


def test_echo_status_started_late_gets_the_current_state(tmp_path):
    with node_process("robustness_ros.nodes.simulator_node", "experiment:=pendulum", stderr_path=tmp_path / "e"):
        client = Client("echo", "joint_states", "--count", "1", "--timeout", "60")
        assert client.finish(90.0)[0] == 0  # the simulator has settled
        late = Client("echo", "status", "--count", "1", "--timeout", "20")
        rc, lines, err = late.finish(40.0)
    assert rc == 0 and "state=1" in " ".join(lines), (lines, err[-1000:])
