name: pendulum_sim
description: >
  The damped pendulum of config/pendulum.yaml, simulated by the external node
  examples/pendulum_sim_node.py (docs/simulator_contract.md). This file tells minRad the
  disturbance space (names, bounds and units the node receives), the attractor check's
  settings and the defaults; the physics lives in the node.
system:
  type: ros          # simulated by ROS nodes that answer <simulator>/evaluate
  dt: 0.04           # the node's step (for logs; the node integrates with its own parameter dt)
  t_max: 40.0
  settings:
    simulators: [/pendulum_sim]   # a goal's simulators field or the server's parameter overrides it
attractor:
  type: fixed_point
  eps: 0.01
  window: 1.0
disturbances:
  - {name: angle, kind: initial_angle, lower: -3.0, upper: 3.0, unit: rad}
  - {name: velocity, kind: initial_velocity, lower: -10.0, upper: 10.0, unit: rad/s}
minrad:
  samples: 32
  iterations: 8
  max_radius: 1.0
  seed: 0
log:
  mode: trials
