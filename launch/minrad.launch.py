"""The MinRad action server and a simulator node running one experiment.

    ros2 launch robustness_ros minrad.launch.py experiment:=laikago_push workers:=2 namespace:=robot1

Goals go to the `minrad` action (robustness_interfaces/action/MinRad); the server publishes the
trials a goal simulates on `live/joint_states`, `live/tf` and `live/robot_description`
(docs/live_view.md). The simulator (`simulator:=false` leaves it out) publishes joint_states, tf,
base_pose, status and outcome, takes disturbances on `disturbance` and `wrench` and publishes
`/clock` (use_sim_time:=true). Every name is relative, so `namespace:=robot1` puts both nodes
and all their topics, services and the action under /robot1. Each argument's default is the
node's own default.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# launch argument (= node parameter) -> default, parameter type, description
SERVER = {
    "workers": ("2", int, "simulator worker processes shared by all goals"),
    "backend": ("process", str, "evaluation pool backend: process, serial, ray or ros"),
    "log_directory": ("", str, "where MCAP logs go ('' = each experiment's log.directory)"),
    "log_mode": ("all", str, "log mode for goals that give none: off, trials, failures, all ('' = the experiment's)"),
}
SIMULATOR = {
    "experiment": ("pendulum", str, "experiment the simulator node runs (a name from config/)"),
    "rate": ("50.0", float, "joint_states publishing rate (Hz)"),
    "real_time_factor": ("1.0", float, "trial playback speed: 1 = real time, 0 = as fast as the rate allows"),
}
BOTH = {
    "use_sim_time": ("false", bool, "stamp messages with /clock, which the simulator node publishes"),
}
NAMESPACE = ("namespace", "", "namespace of both nodes and all their names, e.g. robot1 ('' = the root)")
SIMULATOR_ON = ("simulator", "true", "start the simulator node too (goals do not need it: they have their own "
                "simulators; it shows the experiment's robot settled and takes disturbances by hand)")


def arguments(spec):
    return [DeclareLaunchArgument(name, default_value=default, description=description)
            for name, (default, _kind, description) in spec.items()]


def parameters(spec):
    # typed, so that rate:=50 still reaches the node as a double
    return {name: ParameterValue(LaunchConfiguration(name), value_type=kind) for name, (_d, kind, _t) in spec.items()}


def generate_launch_description():
    namespace = LaunchConfiguration(NAMESPACE[0])
    return LaunchDescription([
        DeclareLaunchArgument(NAMESPACE[0], default_value=NAMESPACE[1], description=NAMESPACE[2]),
        DeclareLaunchArgument(SIMULATOR_ON[0], default_value=SIMULATOR_ON[1], description=SIMULATOR_ON[2]),
        *arguments(SERVER),
        *arguments(SIMULATOR),
        *arguments(BOTH),
        Node(package="robustness_ros", executable="minrad_server", namespace=namespace, output="screen",
             parameters=[parameters(SERVER), parameters(BOTH)]),
        Node(package="robustness_ros", executable="simulator_node", namespace=namespace, output="screen",
             parameters=[parameters(SIMULATOR), parameters(BOTH)],
             condition=IfCondition(LaunchConfiguration(SIMULATOR_ON[0]))),
    ])
