name: analytic_ball
description: Instant closed-form system (recovers inside an ellipsoid); R* = 0.4 exactly, for fast checks of minRad, grids and the CLI.
system:
  type: analytic_ellipsoid
  dt: 0.01
  t_max: 1.0
  settings:
    # physical semi-axes: 80 N of 200 N and 60 N of 100 N -> normalised (0.4, 0.6), R* = 0.4
    semi_axes: [80.0, 60.0]
disturbances:
  - {name: push_x, lower: -200.0, upper: 200.0, unit: N}
  - {name: push_y, lower: -100.0, upper: 100.0, unit: N}
parameters:
  - {name: scale, lower: 0.5, upper: 2.0, default: 1.0}
minrad:
  samples: 16
  iterations: 8
  strategy: critical
  seed: 0
log:
  mode: all
