name: mass_spring
description: >
  Mass on a softening spring (barriers at x = +-a) with viscous damping, at rest at x = 0,
  disturbed by an initial displacement and an initial velocity. Robust = back at rest;
  crossing a barrier while moving outward escapes. From rest it recovers iff |x0| < a.
system:
  type: mass_spring
  dt: 0.1   # measured: the largest dt keeping every label of a dt 0.001 reference at the defaults and
             # the corners of P (the coarsest allowed: 10 steps per attractor.window; bench/dt_study.py, docs/ode_systems.md);
             # tighten it with system.refine: n (dt / n)
  t_max: 25.0
  settings:
    mass: 1.0       # kg
    stiffness: 4.0  # N/m near x = 0
    damping: 0.8    # N s/m
    barrier: 1.0    # m, a
attractor:
  type: fixed_point
  coordinates: [x, x_dot]
  eps: 0.01
  window: 1.0
  settle_time: 40.0
  expected: [0.0, 0.0]
  expected_tolerance: 0.01
failure:
  divergence: 100.0
disturbances:
  - {name: displacement, kind: initial_position, lower: -2.0, upper: 2.0, unit: m}
  - {name: velocity, kind: initial_velocity, lower: -2.0, upper: 2.0, unit: m/s}
parameters:
  - {name: stiffness, lower: 1.0, upper: 10.0, default: 4.0, unit: N/m}
  - {name: damping, lower: 0.2, upper: 2.0, default: 0.8, unit: N s/m}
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
