name: forced_pendulum
description: >
  Damped pendulum driven by a periodic joint torque A cos(2 pi t / T): a small limit cycle
  around hanging. Disturbed by an angle offset and an angular velocity offset at four phases
  of the cycle (0, T/4, T/2, 3T/4 after the forcing's phase 0): a disturbance is recoverable
  only if it is at every one, so R* is the minimum over those phases; robust = back on the
  cycle (phase-aligned); over the top fails.
system:
  type: forced_pendulum
  dt: 0.05   # measured: the largest dt keeping every label of a dt 0.001 reference at the defaults and
             # the corners of P (the coarsest allowed: 20 steps per forcing period; bench/dt_study.py, docs/ode_systems.md);
             # tighten it with system.refine: n (dt / n)
  t_max: 40.0     # s: slow enough for the least damped design (damping 0.5)
  settings:
    mass: 1.0
    length: 1.0
    gravity: 9.81
    damping: 1.0
    torque_amplitude: 2.0   # N m
attractor:
  type: limit_cycle
  period: 1.0               # s, forcing period T (20 steps of dt)
  coordinates: [theta, theta_dot]
  eps: 0.01
  window: 1.0
  settle_time: 60.0
  expected: [0.0, 0.0]      # mean state over one period: oscillating around hanging
  phases: [0.0, 0.25, 0.5, 0.75]   # disturbed at each; R* is the minimum over them
  expected_tolerance: 0.05
failure:
  max_angle: 3.141592653589793
disturbances:
  - {name: angle, kind: initial_angle, lower: -3.0, upper: 3.0, unit: rad}
  - {name: velocity, kind: initial_velocity, lower: -10.0, upper: 10.0, unit: rad/s}
parameters:
  - {name: damping, lower: 0.5, upper: 3.0, default: 1.0, unit: N m s/rad}
  - {name: torque_amplitude, lower: 0.0, upper: 5.0, default: 2.0, unit: N m}
minrad:
  samples: 32
  iterations: 8
  max_radius: 1.0
  seed: 0
optimize:
  method: cmaes
  budget: 40
  resolution: 5
log:
  mode: all
  decimation: 1
