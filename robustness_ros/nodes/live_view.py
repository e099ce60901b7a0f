"""The minrad server's live view: a goal's trials shown as a robot, while it runs.

Under the server's namespace, ``live/joint_states``, ``live/base_pose``, ``live/tf`` (every
link frame) and ``live/robot_description`` (latched, the URDF of the goal's design) show the
trials of the goal that started last, played in simulated time at ``live_speed``
(:data:`RATE` frames a second at most), and ``live/trial`` (robustness_interfaces/TrialOutcome,
its header naming the trial) says which trial plays and how it ended. Trials finish faster than
they play, so the view keeps one waiting: a new closest failure, else the latest trial (every
trial, decimated to what real time allows; the closest failure is shown as soon as the view
is free). Trials come with their trajectories when the goal records them (log mode ``all`` or
``failures`` on the process, serial and ray backends, for systems that record one); otherwise
(log mode ``trials`` or ``off``, the ros backend) the view simulates the closest failure again
when it is found: on the server's shared pool, or (a server whose pool is the ros backend's)
in a worker process of its own. ``live/replay_critical`` (std_srvs/SetBool) loops the closest
failure of the last finished goal (true) or stops (false); a new goal stops the loop. Topics,
frames and a Foxglove layout: docs/live_view.md.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
from std_srvs.srv import SetBool

from robustness_interfaces.msg import TrialOutcome

from ..core.systems.registry import robot_description
from .frames import trajectory_frames
from .robot_topics import RobotTopics
from .ros_backend import RosPool

PREFIX = "live"  # the live view's topics and service, relative to the server's namespace
RATE = 50.0      # frames a second at most
LOOP_GAP = 1.0   # s between two passes of a looped trial


@dataclass
class Shown:
    """One trial to show: how it ended and its trajectory (None: to be simulated again)."""

    trial_id: int
    disturbance: np.ndarray
    recovered: bool
    reason: str
    sim_duration: float
    trajectory: object | None = None
    closest: bool = False  # it was the goal's closest failure when it was offered
    frames: list | None = None  # the trajectory's frames, made when it is first played


class LiveView:
    """The live view of one server node (see the module docstring)."""

    def __init__(self, node, params, shared_pool=lambda: None):
        self.node = node
        self.shared_pool = shared_pool  # the server's pool (None: it has none), to simulate trials again
        self.enabled = params.declare("live_view", True, "publish the trials of the running goal on live/* "
                                      "(joint_states, tf, base_pose, robot_description, trial)", read_only=True)
        self.speed = 1.0
        params.declare("live_speed", 1.0, "playback speed of the live view (1 = real time)",
                       float_range=(0.1, 100.0), apply=lambda v: setattr(self, "speed", float(v)))
        self._cond = threading.Condition()
        self._closed = False
        self._goal: GoalView | None = None
        self._next: Shown | None = None
        self._loop: GoalView | None = None  # the finished goal whose closest failure loops
        self._looped = False                # a pass of the loop just played
        self._last: GoalView | None = None  # the last finished goal
        self._pool = None                   # a worker of its own, when the server has no pool
        if not self.enabled:
            return
        self.topics = RobotTopics(node, PREFIX)
        self.trial_pub = node.create_publisher(TrialOutcome, f"{PREFIX}/trial", 10)
        node.create_service(SetBool, f"{PREFIX}/replay_critical", self._on_replay,
                            callback_group=getattr(node, "callback_group", None))
        self._player = threading.Thread(target=self._play_loop, name="live-view", daemon=True)
        self._player.start()

    # -- the server's side ------------------------------------------------------------

    def goal(self, run) -> GoalView:
        """The view of a goal (a MinRadRun) that starts now: it takes over the live topics."""
        view = GoalView(self, run.experiment, run.parameters, records=run.settings.log_mode in ("all", "failures"))
        if not self.enabled:
            return view
        description = robot_description(run.experiment, run.parameters)
        if description:
            self.topics.describe(description)
        with self._cond:
            self._goal, self._next, self._loop = view, None, None
            self._cond.notify_all()
        return view

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self.enabled:
            self._player.join(timeout=10.0)
        if self._pool is not None:
            self._pool.close()

    # -- inside -------------------------------------------------------------------------

    def _offer(self, view: GoalView, shown: Shown) -> None:
        """Keep ``shown`` as the next trial to play (a closest failure is not replaced by a later trial)."""
        with self._cond:
            if view is not self._goal:
                return
            if shown.closest or self._next is None or not self._next.closest:
                self._next = shown
                self._cond.notify_all()

    def _on_replay(self, request, response):
        with self._cond:
            last = self._last
            if not request.data:
                self._loop = None
                response.success, response.message = True, "stopped looping"
            elif last is None or last.closest is None:
                response.success = False
                response.message = "no finished goal with a failing trial yet" if last is None else \
                    f"the last goal ({last.experiment.name}) found no failing disturbance"
            else:
                self._loop = last
                response.success = True
                response.message = f"looping the closest failure of {last.experiment.name}: {last.describe()}"
            self._cond.notify_all()
        return response

    def _take(self) -> tuple[GoalView, Shown] | None:
        """The next trial to play: the waiting one, else (after a pause) the looped closest failure."""
        with self._cond:
            while not self._closed:
                if self._next is not None:
                    shown, self._next = self._next, None
                    return self._goal, shown
                if self._loop is not None and self._looped:  # a pause between passes, unless work comes
                    self._looped = False
                    self._cond.wait(LOOP_GAP)
                    continue
                if self._loop is not None:
                    self._looped = True
                    return self._loop, self._loop.closest
                self._cond.wait()
        return None

    def _play_loop(self) -> None:
        while True:
            taken = self._take()
            if taken is None:
                return
            view, shown = taken
            try:
                frames = self._frames(view, shown)
            except Exception as exc:  # noqa: BLE001 - the view must not take the server down
                self.node.get_logger().warning(f"live view: cannot show trial {shown.trial_id}: {exc}")
                frames = []
            if frames:
                self._play(view, shown, frames)
            elif self._loop is view:  # nothing to loop (no trajectory): stop rather than spin
                with self._cond:
                    self._loop = None

    def _frames(self, view: GoalView, shown: Shown) -> list:
        """The trial's frames: from its trajectory, or simulated again in the view's own worker
        process (the goal recorded none)."""
        if shown.frames is not None:
            return shown.frames
        if shown.trajectory is None and not view.external:
            from ..core.evaluation import ExperimentSystemFactory
            from ..core.evaluation.pools import open_pool

            pool = view.pool if not isinstance(view.pool, RosPool) else self.shared_pool()
            if pool is None and self._pool is None:
                self._pool = open_pool("process", 1)
            evaluation = (pool or self._pool).evaluate(ExperimentSystemFactory.from_experiment(view.experiment),
                                             np.asarray([shown.disturbance]), parameters=view.parameters, record=True)
            shown.trajectory = evaluation.results[0].trajectory if evaluation.results else None
        shown.frames = trajectory_frames(shown.trajectory)
        return shown.frames

    def _play(self, view: GoalView, shown: Shown, frames: list) -> None:
        """Publish the frames in simulated time (scaled by ``live_speed``), :data:`RATE` a second at most."""
        outcome = TrialOutcome(trial_id=shown.trial_id, names=list(view.experiment.space.names),
                               physical=[float(v) for v in shown.disturbance], recovered=shown.recovered,
                               reason=shown.reason, sim_duration=shown.sim_duration, counted=True)
        outcome.header.frame_id = f"trial_{shown.trial_id}"
        outcome.header.stamp = self.node.get_clock().now().to_msg()
        self.trial_pub.publish(outcome)
        start, shown_at = time.monotonic(), -1.0
        for k, frame in enumerate(frames):
            if self._closed or not self.node.context.ok() or self._interrupted(view):
                return
            if frame.t - shown_at < 1.0 / RATE and k < len(frames) - 1:
                continue
            shown_at = frame.t
            time.sleep(max(0.0, start + frame.t / self.speed - time.monotonic()))
            self.topics.publish(frame, self.node.get_clock().now().to_msg(), f"trial_{shown.trial_id}")

    def _interrupted(self, view: GoalView) -> bool:
        """A newer goal took the view, or a loop started."""
        with self._cond:
            return (view is not self._goal and view is not self._loop) or (
                self._loop is not None and view is not self._loop)


class GoalView:
    """What one goal shows (a sink of its run's context): its trials as they finish
    (:meth:`trial`), then its end (:meth:`finish`)."""

    def __init__(self, live: LiveView, experiment, parameters, records: bool):
        from ..core.systems.external import TYPE_NAME

        self.live = live
        self.experiment = experiment
        self.parameters = dict(parameters)
        self.records = records  # the goal's log mode records trajectories
        self.pool = None        # the goal's pool (:meth:`use`)
        self.external = experiment.system.type == TYPE_NAME  # simulated by outside nodes: not here
        self.closest: Shown | None = None
        self._closest_radius = float("inf")
        self._warned = False

    def use(self, pool) -> None:
        """The pool the goal's trials run on."""
        self.pool = pool

    def trial(self, record) -> None:
        """A finished trial of the goal."""
        if not self.live.enabled:
            return
        result = record.result
        closest = (record.counted and not result.recovered
                   and (self.closest is None or record.radius < self._closest_radius))
        shown = Shown(record.trial_id, np.asarray(record.disturbance, dtype=float), bool(result.recovered),
                      result.reason, float(result.sim_duration), result.trajectory, closest)
        if closest:
            self.closest, self._closest_radius = shown, float(record.radius)
        if result.trajectory is None and (not closest or (self.records and not isinstance(self.pool, RosPool))):
            return  # no trajectory: a closest failure is simulated again, unless the system records none
        if result.trajectory is None and self.external:
            if not self._warned:
                self._warned = True
                self.live.node.get_logger().info(f"live view: {self.experiment.name} is simulated by running "
                                                 "nodes, not here: their own topics show its trials")
            return
        self.live._offer(self, shown)

    def iteration(self, record) -> None:
        """An iteration ended: nothing to show (the view shows trials)."""

    def finish(self) -> None:
        """The goal ended: its closest failure is what ``live/replay_critical`` loops."""
        with self.live._cond:
            self.live._last = self

    def describe(self) -> str:
        c = self.closest
        values = ", ".join(f"{d.name} = {v:.4g} {d.unit}".rstrip()
                           for d, v in zip(self.experiment.space.dimensions, c.disturbance, strict=True))
        return f"trial {c.trial_id} ({values}; {c.reason} after {c.sim_duration:.2f} s)"
