"""The topics of a run log, their message types and the QoS metadata of their channels.

``/run_info``          robustness_interfaces/RunInfo, once, first message (transient local QoS)
``/robot_description`` std_msgs/String, once, the URDF of the simulated robot (transient local)
``/disturbance``       robustness_interfaces/Disturbance, physical values, at each trial start
``/joint_states``      sensor_msgs/JointState, every recorded step of a logged trajectory
``/base_pose``         geometry_msgs/PoseStamped, every recorded step when the trajectory has one
``/tf``                tf2_msgs/TFMessage, every recorded step: ``world`` -> base link and each
                       link in its parent link (the tree robot_state_publisher would publish)
``/trial``             robustness_interfaces/TrialOutcome, at each trial's end
``/iteration``         robustness_interfaces/IterationRecord, after each bisection iteration
``/summary``           robustness_interfaces/MinRadSummary, once, the run's result (both ends, p(r))

Frame ids: a message that carries a pose names the coordinate frame it is in (``world`` for
``/base_pose`` and the base link's transform, the parent link for the others); every other
per-trial message names its trial, ``trial_<id>`` (``/disturbance``, ``/joint_states``,
``/trial``), ``iteration_<k>`` for ``/iteration`` and ``run`` for ``/summary``.

One table, used by the writer (to register channels), the reader (to pick the record
topics) and the schema tests. The QoS metadata is what rosbag2 (Jazzy, metadata version 9)
writes as ``offered_qos_profiles``, so ``ros2 bag play`` republishes each topic with the
QoS it was recorded with.
"""

from __future__ import annotations

import yaml

# topic -> message type
TOPICS = {
    "/run_info": "robustness_interfaces/RunInfo",
    "/robot_description": "std_msgs/String",
    "/disturbance": "robustness_interfaces/Disturbance",
    "/joint_states": "sensor_msgs/JointState",
    "/base_pose": "geometry_msgs/PoseStamped",
    "/tf": "tf2_msgs/TFMessage",
    "/trial": "robustness_interfaces/TrialOutcome",
    "/iteration": "robustness_interfaces/IterationRecord",
    "/summary": "robustness_interfaces/MinRadSummary",
}
RECORD_TOPICS = ("/run_info", "/robot_description", "/disturbance", "/trial", "/iteration", "/summary")
TRAJECTORY_TOPICS = ("/joint_states", "/base_pose", "/tf")
LATCHED_TOPICS = ("/run_info", "/robot_description")  # once per log, for late subscribers of a replay
WORLD = "world"  # the fixed frame of poses


def qos_profile_yaml(*, transient_local: bool = False, depth: int = 10) -> str:
    """The ``offered_qos_profiles`` channel metadata value: a YAML list of one profile."""
    infinite = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE
    profile = {
        "history": "keep_last",
        "depth": depth,
        "reliability": "reliable",
        "durability": "transient_local" if transient_local else "volatile",
        "deadline": dict(infinite),
        "lifespan": dict(infinite),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(infinite),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False)


def channel_metadata(topic: str) -> dict[str, str]:
    """The channel metadata of ``topic``: :data:`LATCHED_TOPICS` are transient local (depth 1)
    so a late subscriber of a replay still gets them; every other topic is volatile."""
    latched = topic in LATCHED_TOPICS
    return {"offered_qos_profiles": qos_profile_yaml(transient_local=latched, depth=1 if latched else 10)}
