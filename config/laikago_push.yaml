name: laikago_push
description: >
  Laikago standing under PD pose control on flat ground, pushed at the trunk for 0.1 s by a
  horizontal force (push_x, push_y). Robust = returns to the standing fixed point of base
  height, roll and pitch without falling or touching the ground with anything but the toes.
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
    push_duration: 0.1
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
  - {name: push_x, kind: push_x, lower: -300.0, upper: 300.0, unit: N}
  - {name: push_y, kind: push_y, lower: -300.0, upper: 300.0, unit: N}
parameters:
  - {name: kp, lower: 0.1, upper: 0.6, default: 0.3}
  - {name: foot_friction, lower: 0.4, upper: 1.2, default: 1.0}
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
