"""use_sim_time over real DDS: simulator_node is the clock (it publishes /clock, which advances,
and stamps everything with it; a played trial moves it by the trial's simulated time), the
minrad server runs goals and stamps its live view with that clock, and replay_node publishes
the replay's time on /clock as `ros2 bag play --clock` does."""

from __future__ import annotations

import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from robustness_interfaces.action import MinRad
from robustness_interfaces.msg import Disturbance, TrialOutcome

from .nodes import Spinner, goal_client, node_process, send, wait_for, wait_future

pytestmark = pytest.mark.ros


def seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class ClockProbe:
    """A test node that records /clock and the joint states and outcomes of ``prefix``."""

    def __init__(self, context, prefix: str = ""):
        self.node = Node("test_clock_probe", context=context)
        self.clock: list[float] = []
        self.joint_states: list[JointState] = []
        self.outcomes: list[TrialOutcome] = []
        self.node.create_subscription(Clock, "/clock", lambda m: self.clock.append(seconds(m.clock)), 1000)
        self.node.create_subscription(JointState, f"{prefix}joint_states", self.joint_states.append, 1000)
        self.node.create_subscription(TrialOutcome, "outcome", self.outcomes.append, 10)
        self.disturbance = self.node.create_publisher(Disturbance, "disturbance", 10)
        self.spinner = Spinner(MultiThreadedExecutor(context=context))
        self.spinner.executor.add_node(self.node)

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()


def test_simulator_node_is_the_clock_and_the_server_follows_it(ros_context, tmp_path):
    probe = ClockProbe(ros_context)
    live = ClockProbe(ros_context, prefix="/live/")
    try:
        with node_process("robustness_ros.nodes.simulator_node", "experiment:=pendulum", "rate:=20.0",
                          "real_time_factor:=10.0", "use_sim_time:=true", stderr_path=tmp_path / "sim.err"):
            assert wait_for(lambda: len(probe.clock) >= 20, 60.0), "no /clock"
            assert probe.clock == sorted(probe.clock) and probe.clock[-1] > probe.clock[0], probe.clock[:5]
            assert wait_for(lambda: len(probe.joint_states) >= 5, 30.0)
            stamp = seconds(probe.joint_states[-1].header.stamp)
            assert stamp <= probe.clock[-1] + 1.0 and stamp < 10_000, (stamp, probe.clock[-1])  # sim time, not wall
            # a played trial moves the clock by its simulated time (at 10x real time)
            before = probe.clock[-1]
            probe.disturbance.publish(Disturbance(names=["angle", "velocity"], values=[1.0, 0.0]))
            assert wait_for(lambda: probe.outcomes, 60.0), "no outcome"
            trial = probe.outcomes[-1]
            assert trial.sim_duration > 1.0
            assert wait_for(lambda: probe.clock[-1] >= before + trial.sim_duration, 30.0), (before, probe.clock[-1])
            assert seconds(trial.header.stamp) >= before + trial.sim_duration - 1e-6
            # the server honours use_sim_time: goals run, its live view is stamped on the simulator's clock
            with node_process("robustness_ros.nodes.minrad_server", "workers:=1", "use_sim_time:=true",
                              "live_speed:=20.0", f"log_directory:={tmp_path}", stderr_path=tmp_path / "server.err"):
                with goal_client(ros_context, MinRad, "minrad", "test_sim_time_client") as action:
                    _, future = send(action, MinRad.Goal(experiment="pendulum", samples=4, iterations=2, seed=2))
                    result = wait_future(future, 120.0).result
                    assert result.success, result.message
                    assert wait_for(lambda: len(live.joint_states) > 5, 60.0), "no live view"
                    stamps = [seconds(m.header.stamp) for m in live.joint_states]
                    assert 0 < min(stamps) and max(stamps) <= probe.clock[-1] + 1.0, (min(stamps), max(stamps))
    finally:
        probe.close()
        live.close()


def test_replay_node_publishes_the_replays_time(ros_context, tmp_path):
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    run = MinRadRun.from_request("pendulum", samples=2, iterations=1, seed=5, log_mode="all",
                                 log_directory=str(tmp_path))
    with SerialPool() as pool:
        run.execute(pool)
    probe = ClockProbe(ros_context)
    try:
        with node_process("robustness_ros.nodes.replay_node", f"log:={run.log_path}", "rate:=20.0",
                          "use_sim_time:=true", "wait_for_subscribers:=1", stderr_path=tmp_path / "replay.err") as proc:
            assert proc.wait(timeout=120) == 0, (tmp_path / "replay.err").read_text()[-2000:]
        assert probe.joint_states and probe.clock, (len(probe.joint_states), len(probe.clock))
        assert probe.clock == sorted(probe.clock) and probe.clock[0] < 1.0
        stamps = [seconds(m.header.stamp) for m in probe.joint_states]
        assert stamps == sorted(stamps) and stamps[-1] <= probe.clock[-1] + 0.5 and stamps[-1] > 1.0
    finally:
        probe.close()
