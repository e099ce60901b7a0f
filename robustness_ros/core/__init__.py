"""The ROS-free core of robustness_ros: spaces, sampling, minRad, attractors, evaluation
pool, optimisation, experiments, reference systems and the MCAP trajectory log.

Nothing under ``robustness_ros.core`` imports ROS; the nodes and the CLI are thin adapters
over it.
"""
