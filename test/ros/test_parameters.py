"""Every parameter of every node, set at run time the way `ros2 param set` does (the node's
set_parameters service over DDS): a read-only one is refused, a live one is validated (a bad
value refused with its reason, nothing changed) and its effect shows."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from action_msgs.msg import GoalStatus
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from robustness_interfaces.action import MinRad, Optimize
from robustness_interfaces.msg import Disturbance, SimulatorStatus, TrialOutcome

from .nodes import Spinner, call, goal_client, node_process, send, wait_for, wait_future

pytestmark = pytest.mark.ros


class Params:
    """A test node's clients of another node's parameter services."""

    def __init__(self, context, target: str):
        self.node = Node(f"test_params_{target}", context=context)
        self.target = target
        self.clients = {name: self.node.create_client(kind, f"{target}/{name}") for name, kind in (
            ("set_parameters", SetParameters), ("get_parameters", GetParameters),
            ("list_parameters", ListParameters), ("describe_parameters", DescribeParameters))}
        self.spinner = Spinner(MultiThreadedExecutor(context=context))
        self.spinner.executor.add_node(self.node)
        assert self.clients["set_parameters"].wait_for_service(timeout_sec=60.0), f"{target} not discovered"

    def descriptors(self) -> dict:
        names = call(self.clients["list_parameters"], ListParameters.Request(), 20.0).result.names
        described = call(self.clients["describe_parameters"], DescribeParameters.Request(names=names), 20.0)
        return {d.name: d for d in described.descriptors}

    def set(self, name, value):
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return call(self.clients["set_parameters"], request, 20.0).results[0]

    def get(self, name):
        values = call(self.clients["get_parameters"], GetParameters.Request(names=[name]), 20.0).values
        return Parameter.from_parameter_msg(type("P", (), {"name": name, "value": values[0]})()).value

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()


def check_read_only(params: Params, live: set[str]) -> None:
    """Every parameter but ``live`` (and rclpy's use_sim_time) is read-only and refuses a set;
    the test for each live one is below."""
    descriptors = params.descriptors()
    assert live <= set(descriptors), sorted(descriptors)
    for name, d in descriptors.items():
        if name in live or name == "use_sim_time":
            assert not d.read_only, name
            continue
        assert d.read_only, f"{params.target}.{name} is neither read-only nor tested as live"
        result = params.set(name, params.get(name))
        assert not result.successful and "read-only" in result.reason, (name, result.reason)


def refused(result, *words) -> bool:
    return not result.successful and all(w in result.reason for w in words)


def test_minrad_server(ros_context, tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    with node_process("robustness_ros.nodes.minrad_server", "workers:=1", f"log_directory:={first}",
                      stderr_path=tmp_path / "server.err"):
        params = Params(ros_context, "minrad_server")
        try:
            check_read_only(params, {"log_mode", "log_directory", "live_speed"})  # live_speed: test_live_view
            assert refused(params.set("log_mode", "bogus"), "log_mode", "'bogus' is not one of",
                           "['off', 'trials', 'failures', 'all']")
            assert params.get("log_mode") == "all"  # unchanged
            (tmp_path / "a_file").write_text("x")
            assert refused(params.set("log_directory", str(tmp_path / "a_file")), "not a directory")
            assert params.set("log_mode", "trials").successful
            assert params.set("log_directory", str(second)).successful
            with goal_client(ros_context, MinRad, "minrad", "test_params_minrad") as action:
                _, future = send(action, MinRad.Goal(experiment="ellipsoid", samples=4, iterations=2, seed=1))
                result = wait_future(future, 120.0).result
            assert result.success, result.message
            from robustness_ros.core.logs.reader import open_log

            path = Path(result.log_path)
            assert path.is_absolute() and path.parent == second  # the new directory, as an absolute path
            with open_log(path) as log:
                assert log.mode == "trials"  # the new default mode
        finally:
            params.close()


def test_optimizer_node(ros_context, tmp_path):
    runs = tmp_path / "runs"
    with node_process("robustness_ros.nodes.optimizer_node", f"output_directory:={tmp_path / 'first'}",
                      stderr_path=tmp_path / "optimizer.err"):
        params = Params(ros_context, "optimizer_node")
        try:
            check_read_only(params, {"output_directory", "log_mode", "server_timeout"})
            assert refused(params.set("log_mode", "sometimes"), "log_mode", "'sometimes' is not one of")
            assert refused(params.set("server_timeout", -1.0), "server_timeout")  # the descriptor's range
            (tmp_path / "a_file").write_text("x")
            assert refused(params.set("output_directory", str(tmp_path / "a_file")), "not a directory")
            # server_timeout: with no minrad server running, a goal gives up after the new timeout
            assert params.set("server_timeout", 0.5).successful
            assert params.set("output_directory", str(runs)).successful
            goal = Optimize.Goal(experiment="ellipsoid", method="cmaes", budget=2, popsize=2, samples=4, iterations=2,
                                 seed=1)
            with goal_client(ros_context, Optimize, "optimize", "test_params_optimize") as action:
                handle, future = send(action, goal)
                response = wait_future(future, 60.0)  # the message says which timeout applied
                assert response.status == GoalStatus.STATUS_ABORTED and "within 0.5 s" in response.result.message
                assert any(runs.iterdir()), "the run directory is not under the new output_directory"
                # log_mode: the candidates' MinRad goals are logged as the new mode says
                logs = tmp_path / "logs"
                assert params.set("log_mode", "trials").successful and params.set("server_timeout", 30.0).successful
                with node_process("robustness_ros.nodes.minrad_server", "workers:=1", f"log_directory:={logs}",
                                  stderr_path=tmp_path / "server.err"):
                    _, future = send(action, goal)
                    result = wait_future(future, 180.0).result
                    assert result.success, result.message
                    assert Path(result.report_path).is_absolute() and Path(result.report_path).parent.parent == runs
            from robustness_ros.core.logs.reader import open_log

            modes = set()
            for path in logs.glob("*.mcap"):
                with open_log(path) as log:
                    modes.add(log.mode)
            assert modes == {"trials"}
        finally:
            params.close()


def stamp_of(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def stamp_rate(msgs) -> float:
    """Messages per second by their header stamps (when the publisher sent them)."""
    return (len(msgs) - 1) / (stamp_of(msgs[-1]) - stamp_of(msgs[0]))


def test_simulator_node(ros_context, tmp_path):
    with node_process("robustness_ros.nodes.simulator_node", "experiment:=pendulum", "rate:=40.0",
                      stderr_path=tmp_path / "sim.err"):
        params = Params(ros_context, "simulator_node")
        node = params.node
        joint_states: list[tuple[float, JointState]] = []
        status: list[SimulatorStatus] = []
        outcomes: list[tuple[float, TrialOutcome]] = []
        node.create_subscription(JointState, "joint_states", lambda m: joint_states.append((time.monotonic(), m)), 100)
        node.create_subscription(SimulatorStatus, "status", lambda m: status.append((time.monotonic(), m)), 100)
        node.create_subscription(TrialOutcome, "outcome", lambda m: outcomes.append((time.monotonic(), m)), 10)
        disturbance = node.create_publisher(Disturbance, "disturbance", 10)
        try:
            live = {"rate", "real_time_factor", "design.damping", "design.length"}
            check_read_only(params, live)
            # rate: the publishing timer follows
            assert refused(params.set("rate", 0.0), "rate")  # the descriptor's range
            assert params.set("rate", 10.0).successful
            start = len(joint_states) + 2  # (one or two may have been on their way)
            assert wait_for(lambda: len(joint_states) >= start + 20, 60.0)
            # from the node's own stamps, not from when a busy machine delivered them; wide bounds
            # that still tell 10 Hz from the 40 Hz it had
            rate = stamp_rate([m for _, m in joint_states[start:]])
            assert 5.0 < rate < 20.0, f"published at {rate:.1f} Hz after setting 10 Hz"
            # real_time_factor: the next trial plays back at the new speed (simulated / factor): its
            # frames are never stamped ahead of that, and the whole is far quicker than real time
            assert params.set("real_time_factor", 4.0).successful
            disturbance.publish(Disturbance(names=["angle", "velocity"], values=[1.0, 0.0]))
            assert wait_for(lambda: outcomes, 60.0), "no outcome"
            trial = outcomes[-1][1]
            played = [m for _, m in joint_states if m.header.frame_id == f"trial_{trial.trial_id}"]
            assert len(played) > 5, f"{len(played)} frames of the trial"
            wall = stamp_of(played[-1]) - stamp_of(played[0])
            sim = trial.sim_duration
            assert sim / 4.0 * 0.9 < wall < sim * 0.75, (wall, sim)
            # design parameters: in bounds accepted (applied at reset: test_simulator_node), out refused
            assert refused(params.set("design.damping", 99.0), "design.damping")
            assert params.set("design.damping", 2.0).successful and params.get("design.damping") == 2.0
            # use_sim_time (rclpy's own), set at run time: the node becomes the clock; it publishes
            # /clock and stamps with it, and its publishing timer (wall clock) goes on
            clocks: list[Clock] = []
            node.create_subscription(Clock, "/clock", clocks.append, 100)
            assert params.set("use_sim_time", True).successful
            assert wait_for(lambda: len(clocks) >= 10, 60.0), "no /clock after use_sim_time was set"
            seen = len(joint_states)
            assert wait_for(lambda: len(joint_states) >= seen + 10, 60.0), "joint_states stopped"
            last = joint_states[-1][1].header.stamp
            assert last.sec < 10_000, f"stamped {last} (wall clock), not with the node's simulated time"
        finally:
            params.close()


@pytest.fixture(scope="module")
def replay_log(tmp_path_factory):
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.logs.reader import open_log
    from robustness_ros.core.minrad.run import MinRadRun

    run = MinRadRun.from_request("pendulum", samples=3, iterations=2, seed=5, log_mode="all",
                                 log_directory=str(tmp_path_factory.mktemp("logs")))
    with SerialPool() as pool:
        run.execute(pool)
    with open_log(run.log_path) as log:
        recorded = [k for k in log.trajectory_steps() if log.trial(k).phase != "attractor"]  # probes record none
        trial = max(recorded, key=lambda k: log.trial(k).sim_duration)
        duration = log.trial(trial).sim_duration
    return run.log_path, trial, duration


def test_replay_node(ros_context, tmp_path, replay_log):
    path, trial, duration = replay_log
    assert duration > 4.0
    from robustness_ros.core.logs.reader import open_log

    with open_log(path) as log:
        recorded = log.trajectory(trial).t
    with node_process("robustness_ros.nodes.replay_node", f"log:={path}", f"trial:={trial}",
                      stderr_path=tmp_path / "replay.err") as proc:
        params = Params(ros_context, "replay_node")
        frames: list[JointState] = []
        params.node.create_subscription(JointState, "joint_states", frames.append, 5000)
        try:
            check_read_only(params, {"rate", "loop"})
            assert refused(params.set("rate", 0.0), "rate")
            # loop: past the end of the trial the node goes on (it played more frames than one
            # pass has); unset, it ends after the pass
            assert params.set("loop", True).successful
            assert wait_for(lambda: len(frames) > len(recorded) + 10, 120.0), "no second pass"
            assert proc.poll() is None, "the replay ended although loop was set"
            assert params.set("loop", False).successful
            # rate: from here at 10x; judged from the stamps of the frames published after the
            # change against the recorded time they cover (the tail of the pass), not by a clock
            assert params.set("rate", 10.0).successful
            after = len(frames) + 2  # (one or two may have been on their way)
            assert proc.wait(timeout=120) == 0
            time.sleep(0.5)  # the last frames are acknowledged before the node exits
        finally:
            params.close()
    tail = frames[after:]
    assert len(tail) > 10, f"only {len(tail)} frames after the rate change"
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in tail]
    covered = recorded[-1] - recorded[-len(tail)]
    ratio = (stamps[-1] - stamps[0]) / covered
    assert 0.05 < ratio < 0.4, f"played {covered:.2f} recorded s in {stamps[-1] - stamps[0]:.2f} s after rate 10"
