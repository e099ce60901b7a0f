"""Replay a trajectory log (MCAP) on joint_states, base_pose and tf with its recorded timing.

    ros2 launch robustness_ros replay.launch.py log:=out/logs/laikago_push-20261214T053448Z-0.mcap trial:=3

`log` is required (a path relative to where ros2 launch runs, or absolute). With
use_sim_time:=true the node publishes the log's time on `/clock` and stamps with it.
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
    "use_sim_time": ("false", bool, "publish the replay's time on /clock and stamp with it"),
}
NAMESPACE = ("namespace", "", "namespace of the node and its topics ('' = the root)")


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument(NAMESPACE[0], default_value=NAMESPACE[1], description=NAMESPACE[2]),
        *[DeclareLaunchArgument(name, default_value=default, description=description)
          for name, (default, _kind, description) in REPLAY.items()],
        Node(package="robustness_ros", executable="replay_node", namespace=LaunchConfiguration(NAMESPACE[0]),
             output="screen",
             parameters=[{name: ParameterValue(LaunchConfiguration(name), value_type=kind)
                          for name, (_d, kind, _t) in REPLAY.items()}]),
    ])
