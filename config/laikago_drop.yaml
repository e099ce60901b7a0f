name: laikago_drop
description: >
  Laikago standing under PD pose control, lifted by drop_height above its standing height
  and released with an extra downward velocity drop_velocity. Robust = lands and returns
  to the standing fixed point (base height, roll, pitch, base velocity) without falling.
system:
  type: laikago
  dt: 0.004166666666666667   # 1/240 s: pybullet's default step, stable under position control
  t_max: 3.0
  settings:
    control_mode: position
    solver_iterations: 30   # pybullet's default 50: the same labels on a 15x15 grid, ~25 % less per step (docs/bullet.md)
    kp: 0.3
    kd: 1.0
    max_force: 40.0
    hip_angle: 0.67
    knee_angle: -1.25
attractor:
  type: fixed_point
  coordinates: [base_z, roll, pitch, base_vx, base_vy, base_vz]
  eps: 0.01
  window: 0.3
  settle_time: 5.0
  expected: [0.354, 0.0, 0.0, 0.0, 0.0, 0.0]   # standing: trunk 0.35 m up, level, at rest
  expected_tolerance: 0.03
failure:
  min_base_height: 0.2
  max_roll: 0.8
  max_pitch: 0.8
  non_foot_contact: true
disturbances:
  - {name: drop_height, kind: drop_height, lower: 0.0, upper: 0.4, unit: m}
  - {name: drop_velocity, kind: drop_velocity, lower: 0.0, upper: 4.0, unit: m/s}
parameters:
  - {name: kp, lower: 0.1, upper: 0.6, default: 0.3}
  - {name: kd, lower: 0.3, upper: 1.0, default: 1.0}
  - {name: knee_angle, lower: -1.6, upper: -0.9, default: -1.25, unit: rad}
minrad:
  samples: 16
  iterations: 6
  max_radius: 1.0
  seed: 0
  workers: 2
optimize:
  method: cmaes
  budget: 24
  resolution: 3
log:
  mode: all
  decimation: 4
