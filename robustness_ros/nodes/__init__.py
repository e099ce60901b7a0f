"""ROS 2 nodes: thin adapters between ROS messages, parameters and actions and the core."""
