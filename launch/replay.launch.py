"""Replay a trajectory log (MCAP) on joint_states and base_pose with its recorded timing.

    ros2 launch robustness_ros replay.launch.py log:=out/logs/laikago_push-20261214T053448Z-0.mcap trial:=3

`log` is required (a path relative to where ros2 launch runs, or absolute).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# launch argument (= node parameter) -> default (None: required), parameter type, description
REPLAY = {
    "log": (None, str, "MCAP log of a run"),
    "trial": ("-1", int, "trial to replay (-1 = every trial with a trajectory)"),
    "rate": ("1.0", float, "playback speed (1 = recorded timing)"),
    "loop": ("false", bool, "start again when the replay ends"),
    "gap": ("0.5", float, "seconds between trials"),
}


def generate_launch_description():
    return LaunchDescription([
        *[DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, _kind, description) in REPLAY.items()],
        Node(package="robustness_ros", executable="replay_node", output="screen",
             parameters=[{name: ParameterValue(LaunchConfiguration(name), value_type=kind)
                          for name, (_d, kind, _t) in REPLAY.items()}]),
    ])
