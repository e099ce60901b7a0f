"""simulator_node over real DDS: JointState at the set rate, Disturbance and WrenchStamped
trials, Evaluate agreeing with the core, parameters taking effect at reset."""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from robustness_interfaces.msg import Disturbance, SimulatorStatus, TrialOutcome
from robustness_interfaces.srv import Evaluate

from .nodes import Spinner, call, node_process, wait_for

pytestmark = pytest.mark.ros

NODE = "robustness_ros.nodes.simulator_node"


def core_trial(experiment, disturbance, parameters=None):
    from robustness_ros.core.model.experiment import load_experiment
    from robustness_ros.core.systems import build_system

    exp = load_experiment(experiment)
    system = build_system(exp)
    system.set_parameters(exp.parameters.resolve(parameters or {}))
    return system.run_trial(np.asarray(disturbance, dtype=float))


class Probe:
    """A test node subscribed to everything the simulator publishes."""

    def __init__(self, context):
        self.node = Node("test_simulator_probe", context=context)
        self.joint_states: list[tuple[float, JointState]] = []
        self.status: list[SimulatorStatus] = []
        self.outcomes: list[TrialOutcome] = []
        self.node.create_subscription(JointState, "joint_states",
                                      lambda m: self.joint_states.append((time.monotonic(), m)), 100)
        self.node.create_subscription(SimulatorStatus, "status", self.status.append, 100)
        self.node.create_subscription(TrialOutcome, "outcome", self.outcomes.append, 10)
        self.disturbance = self.node.create_publisher(Disturbance, "disturbance", 10)
        self.wrench = self.node.create_publisher(WrenchStamped, "wrench", 10)
        self.evaluate = self.node.create_client(Evaluate, "evaluate")
        self.reset = self.node.create_client(Trigger, "reset")
        self.set_params = self.node.create_client(SetParameters, "simulator_node/set_parameters")
        self.spinner = Spinner(MultiThreadedExecutor(context=context))
        self.spinner.executor.add_node(self.node)

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()


@pytest.fixture
def pendulum_sim(ros_context, tmp_path):
    err = tmp_path / "sim.err"
    with node_process(NODE, "experiment:=pendulum", "rate:=40.0", "real_time_factor:=0.0", stderr_path=err) as proc:
        probe = Probe(ros_context)
        found = probe.evaluate.wait_for_service(timeout_sec=60.0)
        assert found, f"simulator services not discovered (exit code {proc.poll()}): {err.read_text()[-2000:]}"
        yield probe
        probe.close()


def test_joint_states_at_the_set_rate(pendulum_sim):
    assert wait_for(lambda: len(pendulum_sim.joint_states) > 5, 20.0)
    publishers = pendulum_sim.node.get_publishers_info_by_topic("/joint_states")
    assert len(publishers) == 1, f"another node publishes joint_states: {[p.node_name for p in publishers]}"
    start = len(pendulum_sim.joint_states)
    assert wait_for(lambda: len(pendulum_sim.joint_states) >= start + 80, 60.0)
    # the rate the node published at, from its own stamps (not from when a busy machine delivered
    # them); the bounds are wide for a loaded machine and still tell 40 Hz from a rate not applied
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in pendulum_sim.joint_states[start:]]
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert 20.0 < rate < 60.0, f"published at {rate:.1f} Hz, set 40 Hz"
    msg = pendulum_sim.joint_states[-1][1]
    assert list(msg.name) and len(msg.position) == len(msg.name)


def test_evaluate_agrees_with_the_core(pendulum_sim):
    for disturbance in ([0.5, 0.0], [2.9, 9.0], [-1.0, -8.0]):
        request = Evaluate.Request(disturbance=Disturbance(names=["angle", "velocity"], values=disturbance))
        response = call(pendulum_sim.evaluate, request, 60.0)
        assert response.success, response.message
        expected = core_trial("pendulum", disturbance)
        assert response.outcome.recovered == expected.recovered
        assert response.outcome.reason == expected.reason
        assert response.outcome.sim_duration == pytest.approx(expected.sim_duration)


def test_evaluate_rejects_unknown_dimension(pendulum_sim):
    request = Evaluate.Request(disturbance=Disturbance(names=["no_such_dim"], values=[1.0]))
    response = call(pendulum_sim.evaluate, request, 30.0)
    assert not response.success and "no_such_dim" in response.message


def test_disturbance_message_runs_a_trial_and_reports_the_outcome(pendulum_sim):
    big = [2.9, 9.0]
    expected = core_trial("pendulum", big)
    pendulum_sim.disturbance.publish(Disturbance(names=["angle", "velocity"], values=big))
    assert wait_for(lambda: pendulum_sim.outcomes, 60.0), "no outcome published"
    outcome = pendulum_sim.outcomes[-1]
    assert outcome.recovered == expected.recovered and list(outcome.physical) == big
    final = SimulatorStatus.RECOVERED if expected.recovered else SimulatorStatus.FAILED
    # outcome and status are two topics: the final status may arrive just after the outcome
    assert wait_for(lambda: pendulum_sim.status[-1].state == final, 10.0), \
        f"last status {pendulum_sim.status[-1].state}, expected {final}"
    assert SimulatorStatus.RECOVERING in [s.state for s in pendulum_sim.status]
    # the trial was played back: joint positions moved away from rest during it
    positions = [m.position[0] for _, m in pendulum_sim.joint_states]
    assert max(abs(p) for p in positions) > 1.0


def test_design_parameter_takes_effect_at_reset(pendulum_sim):
    from robustness_ros.core.model.experiment import load_experiment

    exp = load_experiment("pendulum")
    name = exp.parameters.names[0]
    p = exp.parameters.parameters[0]
    value = p.lower + 0.1 * (p.upper - p.lower)
    request = SetParameters.Request(parameters=[ParameterMsg(
        name=f"design.{name}", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    assert call(pendulum_sim.set_params, request, 20.0).results[0].successful
    out_of_bounds = SetParameters.Request(parameters=[ParameterMsg(
        name=f"design.{name}", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=p.upper * 10))])
    assert not call(pendulum_sim.set_params, out_of_bounds, 20.0).results[0].successful
    assert call(pendulum_sim.reset, Trigger.Request(), 60.0).success
    # find a disturbance whose outcome depends on the parameter, and check the node follows it
    for disturbance in ([2.0, 4.0], [2.5, 6.0], [1.5, 7.0], [2.8, 3.0], [1.0, 8.0], [2.2, 5.0]):
        changed = core_trial("pendulum", disturbance, {name: value})
        if changed.recovered != core_trial("pendulum", disturbance).recovered:
            break
    else:
        pytest.skip("no probe disturbance distinguishes the parameter values")
    request = Evaluate.Request(disturbance=Disturbance(names=["angle", "velocity"], values=disturbance))
    response = call(pendulum_sim.evaluate, request, 60.0)
    assert response.outcome.recovered == changed.recovered


@pytest.mark.parametrize("experiment", ["laikago_push", "laikago_push_mujoco"])
def test_wrench_push_runs_a_trial_on_the_quadruped_shown_in_tf(ros_context, tmp_path, experiment):
    """A push far outside D runs (with a warning naming the dimension); the robot is on /tf
    and robot_description, which a subscriber joining late still gets; on both engines."""
    from tf2_msgs.msg import TFMessage

    err = tmp_path / "sim.err"
    with node_process(NODE, f"experiment:={experiment}", "rate:=50.0", "real_time_factor:=0.0", stderr_path=err):
        probe = Probe(ros_context)
        tf: list[TFMessage] = []
        probe.node.create_subscription(TFMessage, "tf", tf.append, 100)
        try:
            assert probe.evaluate.wait_for_service(timeout_sec=60.0)
            assert wait_for(lambda: probe.joint_states and tf, 60.0)
            description = late_message(probe.node, String, "robot_description")
            assert description is not None, "no robot_description for a late subscriber"
            urdf = ET.fromstring(description.data)
            links = {link.get("name") for link in urdf.iter("link")}
            settled = tf[-1].transforms
            assert [(t.header.frame_id, t.child_frame_id) for t in settled][0] == ("world", "chassis")
            assert {t.child_frame_id for t in settled} == links  # every link of the URDF has its frame
            assert settled[0].transform.translation.z == pytest.approx(0.354, abs=0.03)  # standing
            push = WrenchStamped()
            push.wrench.force.x = 5000.0
            probe.wrench.publish(push)
            assert wait_for(lambda: probe.outcomes, 120.0), "no outcome for the wrench push"
            outcome = probe.outcomes[-1]
            assert not outcome.recovered and outcome.reason
            assert outcome.physical[0] == pytest.approx(5000.0)
            assert outcome.header.frame_id == f"trial_{outcome.trial_id}"
            pushed = lambda: max(m.transforms[0].transform.translation.x for m in tf) > 0.05  # noqa: E731
            assert wait_for(pushed, 10.0), "the base frame did not move with the push"
        finally:
            probe.close()
    text = err.read_text()
    assert "push_x = 5000 N is outside D: push_x in [-300, 300] N" in text, text
    assert "pybullet build time" not in text and "argv[0]" not in text


def late_message(node, msg_type, topic, timeout=20.0):
    """The message a transient-local publisher holds, received by a subscriber created now."""
    got = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = node.create_subscription(msg_type, topic, got.append, qos)
    try:
        wait_for(lambda: got, timeout)
    finally:
        node.destroy_subscription(sub)
    return got[-1] if got else None


def test_status_is_latched_for_a_late_subscriber(pendulum_sim):
    assert wait_for(lambda: pendulum_sim.joint_states, 30.0)  # settled and publishing
    status = late_message(pendulum_sim.node, SimulatorStatus, "status")
    assert status is not None and status.state == SimulatorStatus.SETTLED and status.experiment == "pendulum"


def test_evaluate_refuses_a_disturbance_outside_d_naming_it(pendulum_sim):
    from robustness_ros.core.model.experiment import load_experiment

    angle = load_experiment("pendulum").space.dimensions[0]
    request = Evaluate.Request(disturbance=Disturbance(names=["angle"], values=[99.0]))
    response = call(pendulum_sim.evaluate, request, 30.0)
    assert not response.success
    assert f"angle = 99 {angle.unit} is outside D: angle in [{angle.lower:.6g}, {angle.upper:.6g}]" \
        in response.message, response.message


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_signal_during_playback_shuts_down_cleanly(ros_context, tmp_path, sig):
    import signal

    err = tmp_path / "sim.err"
    with node_process(NODE, "experiment:=pendulum", "rate:=40.0", "real_time_factor:=1.0", stderr_path=err) as proc:
        probe = Probe(ros_context)
        try:
            assert probe.evaluate.wait_for_service(timeout_sec=60.0)
            probe.disturbance.publish(Disturbance(names=["angle"], values=[1.0]))
            assert wait_for(lambda: any(s.state == SimulatorStatus.RECOVERING for s in probe.status), 30.0)
            time.sleep(0.5)  # mid-playback (real time)
            proc.send_signal(getattr(signal, sig))
            assert proc.wait(timeout=20) == 0
        finally:
            probe.close()
    text = err.read_text()
    assert "Traceback" not in text and "terminate called" not in text and "never retrieved" not in text, text


def test_a_namespaced_node_reads_the_shipped_parameter_file(ros_context, tmp_path):
    """config/ros/simulator_node.yaml is keyed /**: under __ns:=/robot1 the node still takes it
    (laikago_push, not its default pendulum), and its names are under /robot1."""
    import subprocess
    import sys

    from .nodes import ROOT, stop_process

    args = [sys.executable, "-m", NODE, "--ros-args", "-r", "__ns:=/robot1", "--params-file",
            str(ROOT / "config" / "ros" / "simulator_node.yaml"), "-p", "rate:=5.0"]
    with open(tmp_path / "sim.err", "w") as err:
        proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err)
    node = Node("test_namespaced_params", context=ros_context)
    spinner = Spinner(MultiThreadedExecutor(context=ros_context))
    spinner.executor.add_node(node)
    try:
        status = late_message(node, SimulatorStatus, "/robot1/status", timeout=120.0)
        assert status is not None, (tmp_path / "sim.err").read_text()[-2000:]
        assert status.experiment == "laikago_push"
    finally:
        spinner.stop()
        node.destroy_node()
        stop_process(proc)


def test_a_trial_that_raises_is_a_failed_trial_with_its_reason(ros_context, tmp_path):
    """The node runs trials through the trial runner as every backend does: a system that
    raises in a trial answers evaluate with a failed outcome naming the exception."""
    from ..faults import write_faulty

    err = tmp_path / "sim.err"
    path = write_faulty(tmp_path, "raise")
    with node_process(NODE, f"experiment:={path}", "real_time_factor:=0.0", stderr_path=err) as proc:
        probe = Probe(ros_context)
        try:
            found = probe.evaluate.wait_for_service(timeout_sec=60.0)
            assert found, f"simulator services not discovered (exit code {proc.poll()}): {err.read_text()[-2000:]}"
            request = Evaluate.Request(disturbance=Disturbance(names=["push_x", "push_y"], values=[150.0, 0.0]))
            response = call(probe.evaluate, request, 60.0)  # |u| = 0.75: beyond fault_from, the trial raises
            assert response.success, response.message
            assert not response.outcome.recovered and response.outcome.reason.startswith("exception: RuntimeError")
            fine = call(probe.evaluate, Evaluate.Request(disturbance=Disturbance(names=["push_x"], values=[10.0])),
                        60.0)
            assert fine.success and fine.outcome.recovered  # and the node lives on
        finally:
            probe.close()
