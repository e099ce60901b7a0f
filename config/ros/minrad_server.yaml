# ros2 run robustness_ros minrad_server --ros-args --params-file config/ros/minrad_server.yaml
/**:   # any node that loads this file, in any namespace
  ros__parameters:
    workers: 2            # simulator worker processes shared by all goals
    backend: process      # process | serial | ray
    ray_address: ""       # with backend ray: "" starts a local Ray (127.0.0.1); host:6379 or auto joins a cluster
    log_directory: ""     # "" = each experiment's log.directory
    log_mode: all         # default for goals that give none: off | trials | failures | all ("" = experiment)
    result_timeout: 900   # s a finished goal's result stays available to clients
    trial_timeout: 0.0    # s of wall clock before a hung trial is stopped and counted failed (0 = no limit)
