"""The MinRad action server and a simulator node running one experiment.

    ros2 launch robustness_ros minrad.launch.py experiment:=laikago_push workers:=2

Goals go to the `minrad` action (robustness_interfaces/action/MinRad); the simulator publishes
joint_states, base_pose, status and outcome and takes disturbances on `disturbance` and `wrench`.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# launch argument (= node parameter) -> default, parameter type, description
SERVER = {
    "workers": ("2", int, "simulator worker processes shared by all goals"),
    "backend": ("process", str, "evaluation pool backend: process, serial or ray"),
    "log_directory": ("", str, "where MCAP logs go ('' = each experiment's log.directory)"),
    "log_mode": ("all", str, "log mode for goals that give none: off, trials, failures, all ('' = the experiment's)"),
}
SIMULATOR = {
    "experiment": ("laikago_push", str, "experiment the simulator node runs (a name from config/)"),
    "rate": ("50.0", float, "joint_states publishing rate (Hz)"),
    "real_time_factor": ("1.0", float, "trial playback speed: 1 = real time, 0 = as fast as the rate allows"),
}


def arguments(spec):
    return [DeclareLaunchArgument(name, default_value=default, description=description)
            for name, (default, _kind, description) in spec.items()]


def parameters(spec):
    # typed, so that rate:=50 still reaches the node as a double
    return {name: ParameterValue(LaunchConfiguration(name), value_type=kind) for name, (_d, kind, _t) in spec.items()}


def generate_launch_description():
    return LaunchDescription([
        *arguments(SERVER),
        *arguments(SIMULATOR),
        Node(package="robustness_ros", executable="minrad_server", output="screen", parameters=[parameters(SERVER)]),
        Node(package="robustness_ros", executable="simulator_node", output="screen",
             parameters=[parameters(SIMULATOR)]),
    ])
