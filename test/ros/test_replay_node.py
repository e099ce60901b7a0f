"""replay_node republishes a logged trial over real DDS, in order, with its recorded timing."""

from __future__ import annotations

import signal
import subprocess
import sys

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from .conftest import spin_until
from .nodes import ROOT, signal_once_up

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def pendulum_log(tmp_path_factory):
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    directory = tmp_path_factory.mktemp("logs")
    run = MinRadRun.from_request("pendulum", samples=3, iterations=2, seed=5, log_mode="all",
                                 log_directory=str(directory))
    with SerialPool() as pool:
        run.execute(pool)
    return run.log_path


def test_replay_publishes_the_trial_in_order_with_recorded_timing(ros_context, pendulum_log):
    """With ``wait_for_subscribers`` the replay starts once this subscriber is matched, so every
    message arrives, in order; timing is judged from the messages' own stamps (never ahead of
    the recorded time, and not grossly behind), not from when a busy machine delivered them."""
    from robustness_ros.core.logs.reader import open_log

    with open_log(pendulum_log) as log:
        trial_id = max(k for k, n in log.trajectory_steps().items() if n > 20)
        expected = log.trajectory(trial_id)
    node = Node("test_replay_listener", context=ros_context)
    received: list[JointState] = []
    node.create_subscription(JointState, "joint_states", received.append, 1000)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    proc = subprocess.Popen([sys.executable, "-m", "robustness_ros.nodes.replay_node", "--ros-args",
                             "-p", f"log:={pendulum_log}", "-p", f"trial:={trial_id}", "-p", "rate:=1.0",
                             "-p", "wait_for_subscribers:=1"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        spin_until(executor, lambda: len(received) >= len(expected), timeout=120.0)
        assert proc.wait(timeout=30) == 0, proc.stderr.read()
        spin_until(executor, lambda: False, timeout=0.2)  # nothing more comes
    finally:
        if proc.poll() is None:
            proc.kill()
        executor.shutdown()
        node.destroy_node()
    assert len(received) == len(expected), f"{len(received)} of {len(expected)} messages"
    got = np.array([list(m.position) for m in received])
    np.testing.assert_array_equal(got, expected.position)
    assert all(m.header.frame_id == f"trial_{trial_id}" for m in received)
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in received])
    played, recorded = stamps - stamps[0], expected.t - expected.t[0]
    # paced by the recorded time: a frame is never sent before its time, so relative to the first
    # one (itself maybe late on a busy machine, hence the slack) none is early, and the whole is
    # not grossly late; a replay at the wrong speed is off by half the trial or more
    assert recorded[-1] > 2.0, "the trial is too short to tell the playback speed"
    early = float(np.max(recorded - played))
    assert early < 0.5, f"a message went out {early:.3f} s ahead of its recorded time"
    assert played[-1] <= 1.5 * recorded[-1] + 1.0, f"played {played[-1]:.2f} s of {recorded[-1]:.2f} s"


def test_replay_of_a_missing_log_says_so(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "robustness_ros.nodes.replay_node", "--ros-args",
                           "-p", f"log:={tmp_path / 'none.mcap'}"], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert "none.mcap" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_looping_replay_stops_cleanly_on_a_signal(pendulum_log, sig):
    # the node is up (rclpy's handlers installed) once it says what it plays; it then plays for
    # a second: a looping replay does not end by itself
    code, err = signal_once_up([sys.executable, "-m", "robustness_ros.nodes.replay_node", "--ros-args",
                                "-p", f"log:={pendulum_log}", "-p", "loop:=true", "-p", "rate:=5.0"],
                               "replaying", getattr(signal, sig), after=1.0, timeout=20)
    assert code == 0
    assert "Traceback" not in err and "terminate called" not in err, err


def test_replay_of_a_robot_log_publishes_its_tf_and_robot_description(ros_context, tmp_path):
    """A pybullet log replayed: /tf with the logged link frames and the log's URDF on
    robot_description (latched: a subscriber that joins late still gets it)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage

    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.logs.reader import open_log
    from robustness_ros.core.minrad.run import MinRadRun

    run = MinRadRun.from_request("bullet_pendulum", samples=2, iterations=1, seed=1, log_mode="all",
                                 log_directory=str(tmp_path))
    with SerialPool() as pool:
        run.execute(pool)
    with open_log(run.log_path) as log:
        description = log.robot_description
        trial = log.trials[-1].trial_id
        expected = log.trajectory(trial)
    node = Node("test_replay_tf", context=ros_context)
    tf: list[TFMessage] = []
    node.create_subscription(TFMessage, "tf", tf.append, 1000)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    proc = subprocess.Popen([sys.executable, "-m", "robustness_ros.nodes.replay_node", "--ros-args",
                             "-p", f"log:={run.log_path}", "-p", f"trial:={trial}", "-p", "loop:=true",
                             "-p", "rate:=4.0"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        assert spin_until(executor, lambda: len(tf) > 20, timeout=60.0), "no /tf from the replay"
        latched = []
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(String, "robot_description", latched.append, qos)
        assert spin_until(executor, lambda: latched, timeout=20.0), "no robot_description for a late subscriber"
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
        executor.shutdown()
        node.destroy_node()
    assert latched[0].data == description and "<robot" in description
    m = tf[-1]
    assert [(t.header.frame_id, t.child_frame_id) for t in m.transforms] == list(
        zip(expected.link_parents, expected.links, strict=True))
    bob = [t.transform.rotation for m in tf for t in m.transforms if t.child_frame_id == "bob"]
    assert len({round(q.y, 6) for q in bob}) > 5  # the pendulum swings in the replayed frames
