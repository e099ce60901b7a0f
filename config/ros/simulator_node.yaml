# ros2 run robustness_ros simulator_node --ros-args --params-file config/ros/simulator_node.yaml
/**:   # any node that loads this file, in any namespace
  ros__parameters:
    experiment: laikago_push   # any experiment in config/
    rate: 50.0                 # joint_states Hz
    real_time_factor: 1.0      # trial playback speed; 0 = one recorded step per tick
    design.kp: 300.0           # design parameters of the experiment (design.<name>, here N m/rad), applied at reset
