name: aliengo_push
description: >
  Unitree Aliengo (20.64 kg, pybullet_data's aliengo/aliengo.urdf) standing under PD joint torques
  (kp in N m/rad, kd in N m s/rad), pushed at the trunk for 0.1 s by a horizontal force (push_x, push_y). Robust = does not tip over and comes back upright and
  at rest wherever its feet ended up; gains by the rule every robot here shares (docs/robots.md).
system:
  type: legged
  dt: 0.002   # 1/500 s: kd dt / I_knee stays below 1 (docs/robots.md)
  t_max: 4.0
  settings:
    urdf: aliengo/aliengo.urdf
    trunk_link: trunk
    joints:                # the roles by name; the URDF's tree gives the same (1st, 2nd, 3rd joint of each leg)
      abduction: ".*_hip_joint"
      hip: ".*_upper_joint"
      knee: ".*_lower_joint"
    stance_height: 0.356   # m, each foot this far below its hip joint, under it (3/4 of the leg's reach)
    toe_offset: 0.0
    hip_angle: 0.78     # rad, the stance solver's start (the knee bends behind the hip)
    knee_angle: -1.559
    control_mode: torque   # tau = kp (q* - q) - kd q', clipped to max_force
    kp: 250.0     # N m/rad: 12 per kg of robot
    kd: 4.0       # N m s/rad: kp / 50, at most I_knee / dt (I_knee = 0.008 kg m^2)
    max_force: 44.4   # N m, the URDF's effort limit
    recovery: upright                # upright and at rest in any stance (the feet may have moved)
    push_duration: 0.1
attractor:
  type: fixed_point
  coordinates: [base_z, roll, pitch, base_vx, base_vy, base_vz]
  eps: 0.01
  window: 0.3
  settle_time: 8.0
  expected: [0.375, 0.0, 0.0, 0.0, 0.0, 0.0]   # standing, level, at rest
  expected_tolerance: 0.05   # RMSE: every design in P stands within it; a fallen robot is > 0.09 away
failure:
  min_base_height: 0.18   # m, about half the standing trunk height
  max_roll: 0.8
  max_pitch: 0.8
  non_foot_contact: true
disturbances:
  - {name: push_x, kind: push_x, lower: -400.0, upper: 400.0, unit: N}   # twice the weight for 0.1 s
  - {name: push_y, kind: push_y, lower: -400.0, upper: 400.0, unit: N}
parameters:
  - {name: kp, lower: 125, upper: 375, default: 250, unit: N m/rad}
  - {name: stance_height, lower: 0.303, upper: 0.392, default: 0.356, unit: m}
  - {name: toe_offset, lower: -0.05, upper: 0.05, default: 0.0, unit: m}   # feet ahead of (behind) the hips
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
