"""Trajectories as ROS messages: the frames a simulator or replay node publishes, one per
recorded step (``joint_states``, ``base_pose``, ``tf``), and the robot's ``robot_description``.
Used by the simulator node (a trial's playback) and the replay node (a log's)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from geometry_msgs.msg import PoseStamped, TransformStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import String

try:  # tf2_msgs comes with every ROS install; the embedded set-up builds a stand-in (vendor/)
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - a set-up without it publishes no /tf
    TFMessage = None
HAS_TF = TFMessage is not None


class Frame(NamedTuple):
    """One step of a trajectory to publish: time (s), joint names and states, base pose
    ``(x, y, z, qx, qy, qz, qw)`` or None for a fixed base, and the link frames as TF
    (child frames, parent frames, (L, 7) transforms) or None."""

    t: float
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray | list
    base_pose: np.ndarray | None
    links: tuple[list[str], list[str], np.ndarray] | None = None


def trajectory_frames(trajectory, offset: float = 0.0) -> list[Frame]:
    """The steps of a core trajectory as frames, their times shifted by ``offset``."""
    if trajectory is None or len(trajectory) == 0:
        return []
    names = list(trajectory.names)
    links = getattr(trajectory, "links", None)
    return [Frame(offset + float(trajectory.t[k]), names, trajectory.position[k], trajectory.velocity[k],
                  [] if trajectory.effort is None else trajectory.effort[k],
                  None if trajectory.base_pose is None else trajectory.base_pose[k],
                  None if not links else (links, trajectory.link_parents, trajectory.link_transforms[k]))
            for k in range(len(trajectory))]


def joint_state(frame: Frame, stamp, frame_id: str = "") -> JointState:
    msg = JointState(name=frame.names, position=[float(v) for v in frame.position],
                     velocity=[float(v) for v in frame.velocity], effort=[float(v) for v in frame.effort])
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    return msg


def transforms(frame: Frame, stamp) -> TFMessage | None:
    """The frame's link frames as a ``tf2_msgs/TFMessage``; None without link frames or
    without tf2_msgs (:data:`HAS_TF`)."""
    if frame.links is None or not HAS_TF:
        return None
    children, parents, values = frame.links
    msg = TFMessage()
    for child, parent, value in zip(children, parents, values, strict=True):
        t = TransformStamped(child_frame_id=child)
        t.header.stamp = stamp
        t.header.frame_id = parent
        v, r = t.transform.translation, t.transform.rotation
        v.x, v.y, v.z, r.x, r.y, r.z, r.w = (float(x) for x in value)
        msg.transforms.append(t)
    return msg


def robot_description(text: str) -> String:
    return String(data=text)


def base_pose(frame: Frame, stamp) -> PoseStamped | None:
    """The frame's base pose in ``world``; None for a fixed-base system."""
    if frame.base_pose is None:
        return None
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = "world"
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in frame.base_pose)
    return msg
