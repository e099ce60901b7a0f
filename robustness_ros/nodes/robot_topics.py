"""The topics that show a robot in RViz or Foxglove, under one prefix: ``joint_states``
(sensor_msgs/JointState), ``base_pose`` (geometry_msgs/PoseStamped in ``world``, floating-base
robots), ``tf`` (tf2_msgs/TFMessage: every link frame, when tf2_msgs is importable) and
``robot_description`` (std_msgs/String, transient local: a late viewer still gets the URDF).
Used by the replay node and the minrad server's live view (``live/...``)."""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from . import frames

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF_QOS = QoSProfile(depth=100)  # tf2's TransformBroadcaster: reliable, volatile, depth 100


class RobotTopics:
    """Publishers of one robot's frames (:class:`frames.Frame`) under ``prefix``."""

    def __init__(self, node, prefix: str = "", depth: int = 10):
        ns = f"{prefix.rstrip('/')}/" if prefix else ""
        self.joint_states = node.create_publisher(JointState, f"{ns}joint_states", depth)
        self.base_pose = node.create_publisher(PoseStamped, f"{ns}base_pose", depth)
        self.tf = node.create_publisher(frames.TFMessage, f"{ns}tf", TF_QOS) if frames.HAS_TF else None
        self.description = node.create_publisher(String, f"{ns}robot_description", LATCHED)

    def publish(self, frame: frames.Frame, stamp, frame_id: str = "") -> None:
        """One frame: its joints, its base pose (floating base) and its link frames (with links)."""
        self.joint_states.publish(frames.joint_state(frame, stamp, frame_id))
        pose = frames.base_pose(frame, stamp)
        if pose is not None:
            self.base_pose.publish(pose)
        tf = frames.transforms(frame, stamp) if self.tf is not None else None
        if tf is not None:
            self.tf.publish(tf)

    def describe(self, urdf: str) -> None:
        """Publish the robot's URDF (latched)."""
        self.description.publish(frames.robot_description(urdf))

    def publishers(self) -> list:
        return [p for p in (self.joint_states, self.base_pose, self.tf, self.description) if p is not None]
