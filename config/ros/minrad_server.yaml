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
    # what goals may load and ask for (docs/security.md), all read-only
    # experiment_directories: ["/srv/experiments"]  # goals' experiment files besides config/ (default: ~/.config/robustness_ros/experiments, examples/)
    allow_custom_systems: false   # may a goal's experiment name system.type "module:Class" (imported and run here)
    limits:                       # the largest value a goal may ask for (larger: refused naming the field)
      samples: 4096
      iterations: 40
      refine_budget: 65536
      verify_samples: 16384
      concurrent_goals: 16        # goals running at once
