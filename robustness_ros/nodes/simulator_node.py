"""simulator_node: one experiment's system, live.

Publishes ``joint_states`` (sensor_msgs/JointState) at ``rate`` Hz, ``base_pose``
(geometry_msgs/PoseStamped in ``world``, floating-base robots), ``tf`` (tf2_msgs/TFMessage:
``world`` -> base link and every link in its parent, when tf2_msgs is importable),
``robot_description`` (std_msgs/String, transient local: the URDF the system loaded) and
``status`` (robustness_interfaces/SimulatorStatus, transient local: a late subscriber gets the
current state). A ``disturbance`` message (robustness_interfaces/Disturbance, physical units
of the experiment's D) or a ``wrench`` message (geometry_msgs/WrenchStamped: a push on the
base, its force mapped onto the experiment's push dimensions (kinds push_x/push_y/push_z),
lasting the experiment's push duration) runs one trial from the settled state (outside D
with a warning naming the dimension); its trajectory is played back on the topics at
``real_time_factor`` (0 = as fast as the rate allows) and the outcome published. Services:
``reset`` (std_srvs/Trigger: apply the design parameters and re-settle) and ``evaluate``
(robustness_interfaces/Evaluate: run a trial to its outcome and return it; a disturbance
outside D is refused, naming the dimension and its bounds; the response's ``warnings`` say what
is wrong with the settled state, e.g. not the expected attractor). With ``exit_with_stdin`` the
node ends when its stdin closes (how minrad_server's ros backend makes sure no simulator it
started outlives it; docs/simulator_contract.md). Design parameters are ROS
parameters ``design.<name>``; a change takes effect at the next reset. With
``use_sim_time:=true`` the node is the clock: it publishes the time it simulates on ``/clock``
(the settled state counts in wall-clock time, a played trial in its own simulated time, an
evaluated one by its simulated duration) and stamps everything with it; its publishing timer
runs in wall-clock time either way (nodes/sim_clock.py).

    ros2 run robustness_ros simulator_node --ros-args -p experiment:=pendulum -p rate:=50.0
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from robustness_interfaces.msg import Disturbance, SimulatorStatus, TrialOutcome
from robustness_interfaces.srv import Evaluate

from ..core.evaluation.trials import run_one
from ..core.model.experiment import ExperimentError, load_experiment
from ..core.model.spaces import DisturbanceSpace, SpaceError
from ..core.model.system import TrialResult
from ..core.systems import build_system
from . import frames
from .parameters import Parameters
from .runtime import run_node
from .sim_clock import SimClock, steady_timer

ORPHAN_GRACE = 10.0  # s an orphaned simulator (its stdin closed) has to stop cleanly before it exits anyway

# the current state for late subscribers (``ros2 topic echo /status`` on a settled simulator)
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF_QOS = QoSProfile(depth=100)  # tf2's TransformBroadcaster: reliable, volatile, depth 100
PUSH_KINDS = {"push_x": 0, "push_y": 1, "push_z": 2}  # disturbance kinds a wrench's force maps onto


# --- this node's messages -----------------------------------------------------------------


def disturbance_vector(space: DisturbanceSpace, names, values) -> np.ndarray:
    """A Disturbance's values as a vector of ``space`` (by name, or in the space's order
    when ``names`` is empty); unknown names or values out of bounds raise the space's error."""
    names, values = list(names), list(values)
    if names:
        if len(names) != len(values):
            raise ValueError(f"{len(names)} names but {len(values)} values")
        return space.vector(dict(zip(names, values, strict=True)))
    return space.vector(values)


def wrench_disturbance(force, space: DisturbanceSpace) -> np.ndarray | None:
    """A wrench's force ``(x, y, z)`` on the space's push dimensions (:data:`PUSH_KINDS`);
    None when the space has none."""
    vector = np.zeros(space.dim)
    mapped = False
    for i, dim in enumerate(space.dimensions):
        if dim.kind in PUSH_KINDS:
            vector[i] = force[PUSH_KINDS[dim.kind]]
            mapped = True
    return vector if mapped else None


def trial_outcome(trial_id: int, space: DisturbanceSpace, disturbance: np.ndarray, result: TrialResult,
                  wall_duration: float) -> TrialOutcome:
    """The outcome message of one trial, its header naming the trial (its stamp is the node's to set)."""
    normalized = [float(v) for v in space.to_normalized(disturbance)]
    outcome = TrialOutcome(trial_id=trial_id, names=list(space.names), normalized=normalized,
                        physical=[float(v) for v in disturbance], recovered=bool(result.recovered),
                        reason=result.reason, sim_duration=float(result.sim_duration), wall_duration=wall_duration,
                        radius=float(np.linalg.norm(normalized)), counted=True)
    outcome.header.frame_id = f"trial_{trial_id}"  # as in the logs: not a pose, so the trial's id
    return outcome


class SimulatorNode(Node):
    """Runs one experiment's system and exposes it on topics and services."""

    def __init__(self):
        super().__init__("simulator_node")
        self.timer = None
        params = Parameters(self)
        name = params.declare("experiment", "pendulum", "experiment to simulate (a name from config/)",
                              read_only=True)
        params.declare("rate", 50.0, "joint_states publishing rate (Hz)", float_range=(0.1, 1000.0),
                       apply=self._set_rate)
        params.declare("real_time_factor", 1.0, "playback speed of trials from the next one on: 1 = real time, "
                       "0 = as fast as the rate allows", float_range=(0.0, 1000.0),
                       apply=lambda v: setattr(self, "real_time_factor", float(v)))
        if params.declare("exit_with_stdin", False, "end when stdin closes (the process that started this "
                          "node, e.g. minrad_server's ros backend, is gone)", read_only=True):
            threading.Thread(target=_exit_when_stdin_closes, name="stdin-watch", daemon=True).start()
        try:
            self.experiment = load_experiment(name)
        except ExperimentError as exc:
            raise ValueError(f"parameter experiment: {exc}") from None
        self.design: dict[str, float] = {}
        for p in self.experiment.parameters.parameters:
            params.declare(f"design.{p.name}", float(p.default),
                           f"design parameter {p.name} [{p.unit}], applied at the next reset (service reset)",
                           float_range=(p.lower, p.upper), check=self._design_check(p.name),
                           apply=lambda v, name=p.name: self.design.__setitem__(name, float(v)))
        self._lock = threading.Lock()  # one trial at a time
        self._stopping = threading.Event()  # set by destroy_node: playback ends, no new trials
        self._settled_frame: frames.Frame | None = None
        self._state = SimulatorStatus.SETTLING
        self._reason = ""
        self._sim_time = 0.0
        self._trial_id = 0

        self.joint_pub = self.create_publisher(JointState, "joint_states", 10)
        self.pose_pub = self.create_publisher(PoseStamped, "base_pose", 10)
        self.status_pub = self.create_publisher(SimulatorStatus, "status", LATCHED)  # late subscribers get the state
        self.outcome_pub = self.create_publisher(TrialOutcome, "outcome", 10)
        self.description_pub = self.create_publisher(String, "robot_description", LATCHED)
        self.tf_pub = self.create_publisher(frames.TFMessage, "tf", TF_QOS) if frames.HAS_TF else None
        trials = MutuallyExclusiveCallbackGroup()
        self.create_subscription(Disturbance, "disturbance", self._on_disturbance, 10, callback_group=trials)
        self.create_subscription(WrenchStamped, "wrench", self._on_wrench, 10, callback_group=trials)
        self.create_service(Trigger, "reset", self._on_reset, callback_group=ReentrantCallbackGroup())
        self.create_service(Evaluate, "evaluate", self._on_evaluate, callback_group=ReentrantCallbackGroup())
        self.clock = SimClock(self)
        self.timer = steady_timer(self, 1.0 / self.rate, self._publish_tick)

        self.system = build_system(self.experiment)
        self._settle()
        self.get_logger().info(f"simulating {self.experiment.name} ({self.experiment.system.type}); "
                               f"disturbance dimensions {self.experiment.space.names}")

    # --- parameters --------------------------------------------------------------------

    def _set_rate(self, rate: float) -> None:
        self.rate = float(rate)
        if self.timer is not None:
            self.timer.timer_period_ns = int(1e9 / self.rate)

    def _design_check(self, name: str):
        def check(value) -> str | None:
            try:
                self.experiment.parameters.resolve({name: value})
            except SpaceError as exc:
                return str(exc)
            return None
        return check

    def _design_values(self) -> dict[str, float]:
        return dict(self.design)

    # --- trials ------------------------------------------------------------------------

    def _settle(self):
        """Apply the design parameters and find the attractor; the settled state is what
        ``joint_states`` shows between trials."""
        self._set_state(SimulatorStatus.SETTLING)
        self.system.set_parameters(self._design_values())
        # not a trial of anyone's: a system that cannot show its settled state fails the node (or the reset)
        rest = self.system.run_trial(np.zeros(self.experiment.space.dim), record=True)
        settled = frames.trajectory_frames(rest.trajectory)
        self._settled_frame = settled[-1] if settled else None
        describe = getattr(self.system, "robot_description", None)
        if describe is not None:  # the URDF the system loaded (the pendulum's changes with the design)
            self._publish(self.description_pub, frames.robot_description(describe()))
        self._set_state(SimulatorStatus.SETTLED)

    def _run(self, disturbance: np.ndarray, play: bool) -> TrialOutcome | None:
        if self._stopping.is_set():
            return None
        with self._lock:
            self._trial_id += 1
            self._set_state(SimulatorStatus.RECOVERING)
            t0 = time.monotonic()
            # as every backend runs a trial: a trial that raises or returns no boolean is a failure with a reason
            result = run_one(self.system, disturbance, record=play)
            wall = time.monotonic() - t0
            start = self.clock.seconds
            if play and result.trajectory is not None:
                self._play(frames.trajectory_frames(result.trajectory))
            self.clock.set(start + result.sim_duration)
            outcome = trial_outcome(self._trial_id, self.experiment.space, disturbance, result, wall)
            outcome.header.stamp = self.clock.stamp()
            self._set_state(SimulatorStatus.RECOVERED if result.recovered else SimulatorStatus.FAILED, result.reason)
            self._publish(self.outcome_pub, outcome)
            return outcome

    def _play(self, steps):
        """Publish a trial's frames: in simulated time scaled by ``real_time_factor``
        (decimated to the publishing rate), or with 0 one recorded frame per tick."""
        rtf, period = self.real_time_factor, 1.0 / self.rate
        start, clock_start = time.monotonic(), self.clock.seconds
        next_t = 0.0
        for k, frame in enumerate(steps):
            if self._stopping.is_set() or not self.context.ok():
                return
            t = frame.t
            if rtf > 0:
                if t < next_t and k < len(steps) - 1:
                    continue
                next_t = t + period * rtf
                time.sleep(max(0.0, start + t / rtf - time.monotonic()))
            else:
                time.sleep(period)
            self._sim_time = t
            self.clock.set(clock_start + t)
            self._publish_frame(frame, f"trial_{self._trial_id}")

    def _warn_outside(self, vector: np.ndarray, what: str) -> None:
        """A trial a topic asked for outside D still runs (to watch what happens); say so."""
        for problem in self.experiment.space.outside(vector):
            self.get_logger().warning(f"{what}: {problem}; simulating it anyway")

    def _on_disturbance(self, msg: Disturbance):
        try:
            vector = disturbance_vector(self.experiment.space, msg.names, msg.values)
        except (SpaceError, ValueError) as exc:
            self.get_logger().warning(f"ignored disturbance: {exc}")
            return
        self._warn_outside(vector, "disturbance")
        outcome = self._run(vector, play=True)
        if outcome is None or not self.context.ok():
            return
        values = ", ".join(f"{n}={v:.4g}" for n, v in zip(self.experiment.space.names, vector, strict=True))
        self.get_logger().info(f"disturbance {values}: {'recovered' if outcome.recovered else 'failed: ' + outcome.reason}")

    def _on_wrench(self, msg: WrenchStamped):
        force = (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z)
        vector = wrench_disturbance(force, self.experiment.space)
        if vector is None:
            self.get_logger().warning(f"experiment {self.experiment.name} has no push dimensions "
                                      f"(kinds {sorted(PUSH_KINDS)}); wrench ignored")
            return
        self._warn_outside(vector, "wrench")
        self._run(vector, play=True)

    def _on_reset(self, _request, response):
        with self._lock:
            self._settle()
        response.success = True
        response.message = f"settled with {self._design_values()}"
        return response

    def _on_evaluate(self, request, response):
        try:
            vector = disturbance_vector(self.experiment.space, request.disturbance.names,
                                                request.disturbance.values)
        except (SpaceError, ValueError) as exc:
            response.success = False
            response.message = f"disturbance: {exc}"
            return response
        outside = self.experiment.space.outside(vector)
        if outside:  # an evaluation answers for D only: refused, naming the dimension and its bounds
            response.success, response.message = False, "disturbance: " + "; ".join(outside)
            return response
        outcome = self._run(vector, play=False)
        if outcome is None:
            response.success, response.message = False, "simulator is shutting down"
            return response
        response.outcome = outcome
        response.warnings = [str(w) for w in getattr(self.system, "warnings", None) or []]
        response.success = True
        return response

    # --- publishing --------------------------------------------------------------------

    def _publish(self, publisher, msg):
        """Publish unless ROS is shutting down (Ctrl-C may land mid-playback)."""
        if not self.context.ok():
            return
        try:
            publisher.publish(msg)
        except Exception:
            if self.context.ok():
                raise

    def _set_state(self, state, reason=""):
        self._state, self._reason = state, reason
        msg = SimulatorStatus(experiment=self.experiment.name, state=state, reason=reason, sim_time=self._sim_time)
        msg.header.stamp = self.clock.stamp()
        self._publish(self.status_pub, msg)

    def _publish_tick(self):
        """The settled state between trials, at ``rate``; its time passes in wall-clock time."""
        if not self._lock.locked() and self._settled_frame is not None:
            self.clock.set(self.clock.seconds + 1.0 / self.rate)
            self._publish_frame(self._settled_frame)

    def _publish_frame(self, frame: frames.Frame, frame_id: str = ""):
        stamp = self.clock.stamp()
        self._publish(self.joint_pub, frames.joint_state(frame, stamp, frame_id))
        pose = frames.base_pose(frame, stamp)
        if pose is not None:
            self._publish(self.pose_pub, pose)
        tf = frames.transforms(frame, stamp) if self.tf_pub is not None else None
        if tf is not None:
            self._publish(self.tf_pub, tf)

    def request_stop(self):
        """Stop taking work and end what runs (called before the executor shuts down)."""
        self._stopping.set()

    def destroy_node(self):
        """Stop playback, let a running trial finish, then destroy the node."""
        self._stopping.set()
        if self._lock.acquire(timeout=30.0):
            self._lock.release()
        return super().destroy_node()


def _exit_when_stdin_closes() -> None:
    """Read stdin until it closes, then stop this node the way SIGTERM does (cleanly): its
    parent died or stopped it, and a simulator nobody owns must not stay behind."""
    try:
        while sys.stdin.buffer.read(4096):
            pass
    except (OSError, ValueError):
        pass
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(ORPHAN_GRACE)  # a clean stop waits for the trial in hand; an orphan must not wait long
    os._exit(1)


def main(args=None):
    return run_node(SimulatorNode, args=args, threads=4)


if __name__ == "__main__":
    raise SystemExit(main())
