name: ellipsoid
description: >
  x_i' = -x_i (1 - sum (x_j / a_j)^2): the basin of the origin is exactly the ellipsoid with
  semi-axes a_i, so R* = min_i a_i / b_i in closed form (b_i the disturbance bounds). With
  a_1 = shape, a_2 = 2 - shape and bounds b = (1, 2): R*(shape) = min(shape, (2 - shape) / 2),
  maximal at shape = 2/3 with R* = 2/3. The ground truth for end-to-end tests.
system:
  type: ellipsoid
  dt: 0.05   # measured: the largest dt keeping every label of a dt 0.001 reference at the defaults and
             # the corners of P (the coarsest allowed: 10 steps per attractor.window; bench/dt_study.py, docs/ode_systems.md);
             # tighten it with system.refine: n (dt / n)
  t_max: 20.0
  settings:
    dim: 2
    shape_sum: 2.0
attractor:
  type: fixed_point
  eps: 0.001
  window: 0.5
  settle_time: 5.0
  expected: [0.0, 0.0]
  expected_tolerance: 0.001
failure:
  divergence: 4.0
disturbances:
  - {name: x1, kind: initial_offset, lower: -1.0, upper: 1.0}
  - {name: x2, kind: initial_offset, lower: -2.0, upper: 2.0}
parameters:
  - {name: shape, lower: 0.2, upper: 1.8, default: 1.0}
minrad:
  samples: 32
  iterations: 10
  max_radius: 1.0
  seed: 0
optimize:
  method: cmaes
  budget: 40
  resolution: 9
log:
  mode: all
  decimation: 1
