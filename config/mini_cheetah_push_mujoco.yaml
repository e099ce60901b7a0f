name: mini_cheetah_push_mujoco
description: >
  mini_cheetah_push on the MuJoCo engine (docs/engines.md), otherwise the same experiment:
  MIT Mini Cheetah (8.85 kg, pybullet_data's mini_cheetah/mini_cheetah.urdf) standing under PD joint torques
  (kp in N m/rad, kd in N m s/rad), pushed at the trunk for 0.1 s by a horizontal force (push_x, push_y). Robust = does not tip over and comes back upright and
  at rest wherever its feet ended up; gains by the rule every robot here shares (docs/robots.md).
system:
  type: legged
  dt: 0.002   # 1/500 s: kd dt / I_knee stays below 1 (docs/robots.md)
  t_max: 4.0
  settings:
    engine: mujoco         # the same experiment as mini_cheetah_push, simulated by MuJoCo
    urdf: mini_cheetah/mini_cheetah.urdf
    trunk_link: body
    joints:                # the roles by name; the URDF's tree gives the same (1st, 2nd, 3rd joint of each leg)
      abduction: "torso_to_abduct_.*_j"
      hip: "abduct_.*_to_thigh_.*_j"
      knee: "thigh_.*_to_knee_.*_j"
    stance_height: 0.292   # m, each foot this far below its hip joint, under it (3/4 of the leg's reach)
    toe_offset: 0.0
    hip_angle: -0.659     # rad, the stance solver's start (the knee bends behind the hip)
    knee_angle: 1.45
    control_mode: torque   # tau = kp (q* - q) - kd q', clipped to max_force
    kp: 110.0     # N m/rad: 12 per kg of robot
    kd: 2.2       # N m s/rad: kp / 50, at most I_knee / dt (I_knee = 0.0077 kg m^2)
    max_force: 17.0   # N m, the robot's published peak torque (its URDF gives none)
    recovery: upright                # upright and at rest in any stance (the feet may have moved)
    push_duration: 0.1
attractor:
  type: fixed_point
  coordinates: [base_z, roll, pitch, base_vx, base_vy, base_vz]
  eps: 0.01
  window: 0.3
  settle_time: 8.0
  expected: [0.303, 0.0, 0.0, 0.0, 0.0, 0.0]   # standing, level, at rest
  expected_tolerance: 0.05   # RMSE: every design in P stands within it; a fallen robot is > 0.09 away
failure:
  min_base_height: 0.15   # m, about half the standing trunk height
  max_roll: 0.8
  max_pitch: 0.8
  non_foot_contact: true
disturbances:
  - {name: push_x, kind: push_x, lower: -170.0, upper: 170.0, unit: N}   # twice the weight for 0.1 s
  - {name: push_y, kind: push_y, lower: -170.0, upper: 170.0, unit: N}
parameters:
  - {name: kp, lower: 55, upper: 165, default: 110, unit: N m/rad}
  - {name: stance_height, lower: 0.248, upper: 0.321, default: 0.292, unit: m}
  - {name: toe_offset, lower: -0.03, upper: 0.05, default: 0.0, unit: m}   # feet ahead of (behind) the hips; further back, pybullet's contacts jitter too much to find the fixed point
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
