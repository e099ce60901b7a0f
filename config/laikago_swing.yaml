name: laikago_swing
description: >
  Laikago standing under PD pose control on a ground that shakes horizontally (along x) as
  x(t) = amplitude sin(2 pi frequency t) for shake_duration s (the seed's swing test). The
  shaking is simulated exactly in the ground's frame as the extra inertial acceleration
  -x''(t) added to gravity. Robust = still standing at the fixed point after the shaking.
system:
  type: laikago
  dt: 0.004166666666666667   # 1/240 s: pybullet's default step, stable under position control
  t_max: 4.0
  settings:
    control_mode: position
    kp: 0.3
    kd: 1.0
    max_force: 40.0
    hip_angle: 0.67
    knee_angle: -1.25
    shake_duration: 2.0
    shake_axis: x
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
  - {name: amplitude, kind: shake_amplitude, lower: 0.0, upper: 0.1, unit: m}
  - {name: frequency, kind: shake_frequency, lower: 0.0, upper: 4.0, unit: Hz}
parameters:
  - {name: kp, lower: 0.1, upper: 0.6, default: 0.3}
  - {name: foot_friction, lower: 0.4, upper: 1.2, default: 1.0}
  - {name: base_mass, lower: 9.0, upper: 18.0, default: 13.715, unit: kg}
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
