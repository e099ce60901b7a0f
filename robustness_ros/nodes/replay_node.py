"""replay_node: republishes logged trials on ``joint_states`` with their recorded timing.

Reads a run's MCAP log (:mod:`robustness_ros.core.logs.reader`) and plays one trial (``trial:=K``) or every
trial that has a trajectory (``trial:=-1``, in order, ``gap`` seconds apart) on
``joint_states`` (sensor_msgs/JointState), ``base_pose`` (geometry_msgs/PoseStamped) and
``tf`` (the logged link frames), with the log's ``robot_description`` (transient local), so
RViz or Foxglove show the robot. ``rate`` scales time (2.0 = twice as fast); ``loop`` repeats;
without it the node exits when the replay is done, after its subscribers acknowledged every
message (5 s at most). ``wait_for_subscribers:=N`` holds the replay until N subscriptions of
``joint_states`` are matched, so a subscriber that is still being discovered misses nothing.
With ``use_sim_time:=true`` the node is the clock, as ``ros2 bag play --clock`` is: it publishes
the replay's time (recorded seconds played, from 0, on across loops) on ``/clock`` and stamps
with it; its playback runs on a wall-clock timer either way.

    ros2 run robustness_ros replay_node --ros-args -p log:=logs/run.mcap -p trial:=3
"""

from __future__ import annotations

import time

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future

from ..core.logs.reader import LogReadError, open_log
from . import frames
from .parameters import Parameters
from .robot_topics import RobotTopics
from .runtime import run_node
from .sim_clock import SimClock, steady_timer

CLOCK_PERIOD = 0.01  # s of replay time between /clock messages (with use_sim_time)


def replay_frames(path: str, trial: int = -1, gap: float = 0.5) -> list[tuple[int, frames.Frame]]:
    """``(trial_id, frame)`` pairs of a log, on one timeline starting at 0: one trial, or
    every trial with a trajectory ``gap`` s apart."""
    return read_log(path, trial, gap)[0]


def read_log(path: str, trial: int = -1, gap: float = 0.5) -> tuple[list[tuple[int, frames.Frame]], str]:
    """:func:`replay_frames` and the log's robot_description ("" when it has none)."""
    with open_log(path) as log:
        steps = log.trajectory_steps()
        if trial >= 0:
            log.trial(trial)  # unknown trial ids raise LogReadError naming the log
            trial_ids = [trial]
        else:
            trial_ids = sorted(k for k, n in steps.items() if n > 0)
            if not trial_ids:
                raise LogReadError(f"{path}: no trial has a recorded trajectory (log mode {log.mode!r}); "
                                   "record with log_mode all or failures")
        played, offset = [], 0.0
        for k in trial_ids:
            played += [(k, frame) for frame in frames.trajectory_frames(log.trajectory(k), offset)]
            offset = (played[-1][1].t if played else offset) + gap
        return played, log.robot_description


class ReplayNode(Node):
    """Plays frames from a log on a timer, in recorded time scaled by ``rate``."""

    def __init__(self):
        super().__init__("replay_node")
        params = Parameters(self)
        path = params.declare("log", "", "MCAP log of a run (required)", read_only=True)
        trial = params.declare("trial", -1, "trial to replay (-1 = every trial with a trajectory)", read_only=True)
        self.speed = 1.0
        self._start = time.monotonic()
        params.declare("rate", 1.0, "playback speed (1 = recorded timing), changed mid-replay from where it is",
                       float_range=(0.01, 100.0), apply=self._set_speed)
        params.declare("loop", False, "start again when the replay ends", apply=lambda v: setattr(self, "loop", v))
        gap = params.declare("gap", 0.5, "seconds between trials (lays out the timeline at start)",
                             float_range=(0.0, 60.0), read_only=True)
        self.wait_for = int(params.declare("wait_for_subscribers", 0, "start once this many joint_states "
                                           "subscriptions are matched (0 = at once)", read_only=True,
                                           check=lambda v: "" if v >= 0 else f"must be >= 0, got {v}"))
        if not path:
            raise ValueError("parameter log: give the MCAP log to replay (-p log:=PATH)")
        try:
            self.frames, description = read_log(path, int(trial), float(gap))
        except LogReadError as exc:
            raise ValueError(str(exc)) from None
        self.topics = RobotTopics(self, depth=50)
        self.joint_pub = self.topics.joint_states
        if description:  # latched, as the simulator publishes it
            self.topics.describe(description)
        self.done = Future()
        self.published = 0
        self._next = 0
        self._start = time.monotonic()
        self._played = 0.0  # replay time of the passes before this one (loop)
        self.clock = SimClock(self)
        self._waiting = self.wait_for > 0
        self.timer = steady_timer(self, 0.002, self._tick)
        trials = sorted({trial_id for trial_id, _ in self.frames})
        waiting = f", once {self.wait_for} subscriber(s) match" if self._waiting else ""
        self.get_logger().info(f"replaying {len(self.frames)} steps of trial(s) {trials} from {path} "
                               f"at {self.speed}x{waiting}")

    def _set_speed(self, speed: float) -> None:
        """Keep the playback position where it is and go on at ``speed``."""
        now = time.monotonic()
        position = (now - self._start) * self.speed
        self.speed = float(speed)
        self._start = now - position / self.speed

    def _tick(self):
        if self._waiting:
            if self.joint_pub.get_subscription_count() < self.wait_for:
                return
            self._waiting = False
            self._start = time.monotonic()
            self.get_logger().info(f"{self.joint_pub.get_subscription_count()} subscriber(s) matched: starting")
        elapsed = (time.monotonic() - self._start) * self.speed
        if self._played + elapsed - self.clock.seconds >= CLOCK_PERIOD:
            self.clock.set(self._played + elapsed)
        while self._next < len(self.frames) and self.frames[self._next][1].t <= elapsed:
            self._publish(*self.frames[self._next])
            self._next += 1
        if self._next >= len(self.frames):
            if self.loop:
                self._played += elapsed
                self._next, self._start = 0, time.monotonic()
            elif not self.done.done():
                self.timer.cancel()
                acked = all(pub.wait_for_all_acked(Duration(seconds=5.0)) for pub in self.topics.publishers())
                self.get_logger().info(f"replay finished ({self.published} messages"
                                       f"{'' if acked else '; not every subscriber acknowledged them'})")
                self.done.set_result(True)

    def _publish(self, trial_id: int, frame: frames.Frame):
        self.topics.publish(frame, self.clock.stamp(self._played + frame.t), frame_id=f"trial_{trial_id}")
        self.published += 1


def main(args=None) -> int:
    """Spin until the replay is done (or forever with loop); Ctrl-C/SIGTERM end it cleanly."""
    return run_node(ReplayNode, args=args, threads=1, until=lambda node: node.done)


if __name__ == "__main__":
    raise SystemExit(main())
