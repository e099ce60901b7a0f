"""The minrad server's live view over real DDS: a goal's trials appear on live/joint_states,
live/tf and live/robot_description while it runs (trajectories from the goal's own trials on
the process backend; the closest failure simulated again when the goal records none, on the
ros backend), and live/replay_critical loops the last goal's closest failure."""

from __future__ import annotations

import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool

from robustness_interfaces.action import MinRad
from robustness_interfaces.msg import TrialOutcome

from .nodes import Spinner, call, goal_client, node_process, send, wait_for, wait_future

pytestmark = pytest.mark.ros

SERVER = "robustness_ros.nodes.minrad_server"


class LiveProbe:
    """A test node subscribed to the live view's topics, with a client of its replay service."""

    def __init__(self, context):
        from tf2_msgs.msg import TFMessage

        self.node = Node("test_live_probe", context=context)
        self.joint_states: list[JointState] = []
        self.tf: list = []
        self.descriptions: list[str] = []
        self.trials: list[TrialOutcome] = []
        self.subscriptions = [
            self.node.create_subscription(JointState, "/live/joint_states", self.joint_states.append, 1000),
            self.node.create_subscription(TFMessage, "/live/tf", self.tf.append, 1000),
            self.node.create_subscription(TrialOutcome, "/live/trial", self.trials.append, 100),
            self.node.create_subscription(String, "/live/robot_description", lambda m: self.descriptions.append(m.data),
                                          QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)),
        ]
        self.replay = self.node.create_client(SetBool, "/live/replay_critical")
        self.spinner = Spinner(MultiThreadedExecutor(context=self.node.context))
        self.spinner.executor.add_node(self.node)

    def matched(self) -> bool:
        return all(s.get_publisher_count() > 0 for s in self.subscriptions)

    def frames_of(self, trial_id: int) -> list[JointState]:
        return [m for m in self.joint_states if m.header.frame_id == f"trial_{trial_id}"]

    def passes_of(self, trial_id: int) -> list[list[float]]:
        """The stamps of the trial's frames, split into passes (a pause of more than 0.5 s between two)."""
        stamps = sorted(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in self.frames_of(trial_id))
        passes = [stamps[:1]] if stamps else []
        for previous, stamp in zip(stamps, stamps[1:], strict=False):
            if stamp - previous > 0.5:
                passes.append([])
            passes[-1].append(stamp)
        return passes

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()


@pytest.fixture
def probe(ros_context):
    probe = LiveProbe(ros_context)
    yield probe
    probe.close()


def closest_failure_trial(log_path: str) -> tuple[int, list[float]]:
    """The log's counted failing trial of smallest radius: (its id, its disturbance)."""
    from robustness_ros.core.logs.reader import open_log

    with open_log(log_path) as log:
        failed = [t for t in log.trials if t.counted and not t.recovered and t.iteration >= 0]
        best = min(failed, key=lambda t: t.radius)
        return best.trial_id, list(best.physical)


def test_a_goals_trials_appear_on_the_live_topics_and_the_critical_one_loops(ros_context, probe, tmp_path):
    with node_process(SERVER, "workers:=2", "live_speed:=20.0", f"log_directory:={tmp_path}",
                      stderr_path=tmp_path / "server.err"):
        assert wait_for(probe.matched, 60.0), "the live topics were not discovered"
        with goal_client(ros_context, MinRad, "minrad", "test_live_client") as action:
            _, future = send(action, MinRad.Goal(experiment="bullet_pendulum", samples=2, iterations=2, seed=0))
            result = wait_future(future, 300.0).result
            assert result.success, result.message
            # the goal's own trials (log mode all): several, each under its trial id, with the robot's frames
            assert wait_for(lambda: len({t.trial_id for t in probe.trials}) >= 3, 60.0), probe.trials
            # (the first trial's frames may go before the server's publisher matched this probe; the
            # last may be playing still; this probe's callbacks may lag behind)
            played = probe.trials[1:-1]
            assert wait_for(lambda: all(probe.frames_of(t.trial_id) for t in played), 30.0), \
                [(t.trial_id, len(probe.frames_of(t.trial_id))) for t in probe.trials]
            assert probe.tf and {t.child_frame_id for t in probe.tf[-1].transforms}
            assert probe.descriptions and "<robot" in probe.descriptions[-1]
            # the critical trial, looped on request: its frames come again, pass after pass
            critical, disturbance = closest_failure_trial(result.log_path)
            response = call(probe.replay, SetBool.Request(data=True), 30.0)
            assert response.success and f"trial {critical} " in response.message, response.message
            before = sum(t.trial_id == critical for t in probe.trials)
            assert wait_for(lambda: sum(t.trial_id == critical for t in probe.trials) >= before + 2, 60.0)
            looped = [t for t in probe.trials if t.trial_id == critical][-1]
            assert not looped.recovered and list(looped.physical) == pytest.approx(disturbance)
            # live_speed 20: a pass (passes are a second apart) takes a twentieth of the trial's
            # simulated time by its frames' stamps; a wide bound still tells it from real time
            # (the trial messages may arrive before the frames of their pass: wait for the frames of
            # two passes, so the one before the last is whole)
            assert wait_for(lambda: len(probe.passes_of(critical)) >= 3, 60.0), probe.passes_of(critical)
            one_pass = probe.passes_of(critical)[-2]
            assert len(one_pass) > 5 and one_pass[-1] - one_pass[0] < 0.3 * looped.sim_duration, one_pass
            assert call(probe.replay, SetBool.Request(data=False), 30.0).success


def test_without_recorded_trajectories_the_closest_failure_is_simulated_again(ros_context, probe, tmp_path):
    """The ros backend returns no trajectories: the view simulates the closest failure itself."""
    with node_process(SERVER, "workers:=1", "live_speed:=20.0", f"log_directory:={tmp_path}",
                      stderr_path=tmp_path / "server.err"):
        assert wait_for(probe.matched, 60.0), "the live topics were not discovered"
        with goal_client(ros_context, MinRad, "minrad", "test_live_ros_client") as action:
            _, future = send(action, MinRad.Goal(experiment="pendulum", samples=4, iterations=3, seed=1,
                                                 backend="ros"))
            result = wait_future(future, 300.0).result
            assert result.success, result.message
            assert wait_for(lambda: any(not t.recovered for t in probe.trials), 60.0), probe.trials
            failed = [t for t in probe.trials if not t.recovered]
            assert wait_for(lambda: len(probe.frames_of(failed[0].trial_id)) > 5, 30.0), probe.trials
            assert list(probe.frames_of(failed[0].trial_id)[0].name) == ["theta"]


def test_the_foxglove_layout_shows_the_live_topics():
    """docs/foxglove/live_layout.json: a 3D panel drawing live/robot_description from world, and
    every topic it names one the live view (or the minrad action) publishes."""
    import json
    import re

    from robustness_ros.nodes.live_view import PREFIX

    from .nodes import ROOT

    layout = json.loads((ROOT / "docs" / "foxglove" / "live_layout.json").read_text())
    config = layout["configById"]
    three_d = config["3D!robot"]
    urdf = [layer for layer in three_d["layers"].values() if layer["layerId"] == "foxglove.Urdf"]
    assert urdf[0]["topic"] == f"/{PREFIX}/robot_description" and three_d["followTf"] == "world"
    published = {f"/{PREFIX}/{name}" for name in ("joint_states", "base_pose", "tf", "robot_description", "trial")}
    named = set(three_d["topics"])
    for panel in config.values():
        named.update(m.group(0) for path in [panel.get("topicPath", "")] + [p["value"] for p in panel.get("paths", [])]
                     for m in [re.match(r"(/\w+)+(?=[.\[]|$)", path)] if m)
    assert named - {"/minrad/_action/feedback"} <= published, named - published
    assert f"/{PREFIX}/joint_states" in named and f"/{PREFIX}/trial" in named
