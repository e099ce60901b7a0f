name: laikago_drop
description: >
  Laikago standing under PD joint torques (kp in N m/rad, kd in N m s/rad), tilted nose-down
  (or up) by drop_pitch about its trunk, lifted by drop_height above the settled robot's lowest
  point and released at rest. Two independent dimensions: the impact speed sqrt(2 g h) and the
  landing attitude. Robust = does not tip over and comes back upright and at rest wherever its
  feet ended up.
system:
  type: legged
  dt: 0.002   # 1/500 s: explicit PD torques at kp 300, kd 8 are stable here (not at 1/240, docs/bullet.md)
  t_max: 4.0
  settings:
    urdf: laikago/laikago_toes_zup.urdf   # pybullet_data's z-up Laikago
    joints:                # the roles by name; the URDF's tree gives the same (1st, 2nd, 3rd joint of each leg)
      abduction: ".*_hip_motor_2_chassis_joint"
      hip: ".*_upper_leg_2_hip_motor_joint"
      knee: ".*_lower_leg_2_upper_leg_joint"
    control_mode: torque   # tau = kp (q* - q) - kd q', clipped to max_force
    kp: 300.0     # N m/rad
    kd: 8.0       # N m s/rad
    max_force: 40.0   # N m
    recovery: upright                # upright and at rest in any stance (the feet may have moved)
    upright_height_tolerance: 0.03   # m, base height back within this of the settled one
    upright_tilt_tolerance: 0.1      # rad, roll and pitch back within this of the settled ones
    rest_speed: 0.03                 # m/s, base speed below this
    rest_angular_speed: 0.2          # rad/s, base angular speed below this
    rest_joint_speed: 0.2            # rad/s, every joint speed below this
    stance_height: 0.296   # m, each toe this far below its hip (pitch) joint: the height of the first experiments' pose
    toe_offset: 0.0        # m, toes under the hips (the first experiments' raked pose had them 0.122 m behind: docs/bullet.md)
    hip_angle: 0.67        # rad, the stance solver's start (the knee bends behind the hip)
    knee_angle: -1.25
attractor:
  type: fixed_point
  coordinates: [base_z, roll, pitch, base_vx, base_vy, base_vz]
  eps: 0.01
  window: 0.3
  settle_time: 8.0
  expected: [0.346, 0.0, 0.0, 0.0, 0.0, 0.0]   # standing: trunk 0.35 m up, level, at rest
  expected_tolerance: 0.05   # RMSE: every design in P stands within it; a fallen robot is > 0.09 away
failure:
  min_base_height: 0.2
  max_roll: 0.8
  max_pitch: 0.8
  non_foot_contact: true
disturbances:
  - {name: drop_height, kind: drop_height, lower: 0.0, upper: 0.4, unit: m}
  - {name: drop_pitch, kind: drop_pitch, lower: -0.5, upper: 0.5, unit: rad}
parameters:
  - {name: kp, lower: 150.0, upper: 450.0, default: 300.0, unit: N m/rad}
  - {name: kd, lower: 4.0, upper: 10.0, default: 8.0, unit: N m s/rad}
  - {name: toe_offset, lower: -0.13, upper: 0.08, default: 0.0, unit: m}   # toes ahead of (behind) the hips; -0.122 the raked pose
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
  decimation: 10   # 50 Hz logged: what a viewer needs; measured sizes in docs/logging.md
