name: bullet_pendulum
description: >
  Damped pendulum (point mass on a massless rod, joint viscous damping) hanging at rest,
  disturbed by an initial angle and an initial angular velocity. Robust = swings back to
  hanging still; going over the top (|theta| > pi) settles at another equilibrium and fails.
  The pybullet twin of the ODE experiment "pendulum" (same physics, settings, disturbances
  and bounds; urdf/pendulum.urdf), so the two minimal radii cross-check each other.
system:
  type: bullet_pendulum
  dt: 0.002        # pybullet semi-implicit Euler; 1/240 s also works (see docs/bullet.md)
  t_max: 40.0     # s: slow enough for the least damped design (damping 0.5)
  settings:
    mass: 1.0        # kg, point mass m
    length: 1.0      # m, rod length l
    gravity: 9.81    # m/s^2
    damping: 1.0     # N m s/rad, joint viscous damping c
attractor:
  type: fixed_point
  coordinates: [theta, theta_dot]
  eps: 0.01
  window: 1.0
  settle_time: 60.0
  expected: [0.0, 0.0]
  expected_tolerance: 0.01
failure:
  max_angle: 3.141592653589793
disturbances:
  - {name: angle, kind: initial_angle, lower: -3.0, upper: 3.0, unit: rad}
  - {name: velocity, kind: initial_velocity, lower: -10.0, upper: 10.0, unit: rad/s}
parameters:
  - {name: damping, lower: 0.5, upper: 3.0, default: 1.0, unit: N m s/rad}
  - {name: length, lower: 0.5, upper: 2.0, default: 1.0, unit: m}
minrad:
  samples: 32
  iterations: 8
  max_radius: 1.0
  seed: 0
  workers: 2
optimize:
  method: cmaes
  budget: 40
  resolution: 5
log:
  mode: all
  decimation: 20   # 25 Hz logged, as its ODE twin; measured sizes in docs/logging.md
