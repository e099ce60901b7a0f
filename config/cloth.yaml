name: cloth
description: >
  A 4 x 4 mass-spring cloth hanging from a bar that is shaken horizontally (period 0.5 s):
  a limit cycle. Pushed by a velocity given to every free node (out of plane y, vertical z);
  robust = back on the cycle (bottom row, phase-aligned); swinging a bottom node above the bar
  (flipped) or over-stretching a spring (torn) fails. The settling check flags a cloth that
  settled upright (try system.settings.start=up).
system:
  type: cloth
  dt: 0.0025   # measured: the largest dt keeping every label of a dt 0.001 reference at the defaults and
               # the corners of P (0.004 misses a strain peak that tears the drag 0.08, stiffness 30
               # cloth; bench/dt_study.py, docs/ode_systems.md); tighten it with system.refine: n
  t_max: 10.0
  settings:
    rows: 4
    cols: 4
    spacing: 0.1          # m
    node_mass: 0.01       # kg
    stiffness: 100.0      # N/m
    spring_damping: 0.05  # N s/m
    drag: 0.02            # N s/m
    gravity: 9.81
    drive_amplitude: 0.02 # m
    start: down
attractor:
  type: limit_cycle
  period: 0.5
  coordinates: [x_3_0, y_3_0, z_3_0, x_3_1, y_3_1, z_3_1, x_3_2, y_3_2, z_3_2, x_3_3, y_3_3, z_3_3]
  eps: 0.002
  window: 1.0
  settle_time: 20.0
  # mean bottom-row positions over a period when hanging down (about 0.3 m below the bar)
  expected: [0.0, 0.0, -0.3, 0.1, 0.0, -0.3, 0.2, 0.0, -0.3, 0.3, 0.0, -0.3]
  expected_tolerance: 0.03
failure:
  flip_height: 0.0
  max_strain: 0.5
disturbances:
  - {name: push_y, kind: push_y, lower: -4.0, upper: 4.0, unit: m/s}
  - {name: push_z, kind: push_z, lower: -4.0, upper: 4.0, unit: m/s}
parameters:
  - {name: drag, lower: 0.005, upper: 0.08, default: 0.02, unit: N s/m}
  - {name: stiffness, lower: 30.0, upper: 300.0, default: 100.0, unit: N/m}
minrad:
  samples: 16
  iterations: 6
  max_radius: 1.0
  seed: 0
optimize:
  method: cmaes
  budget: 24
  resolution: 4
log:
  mode: all
  decimation: 16
