name: cloth
description: >
  A 4 x 4 mass-spring cloth standing upside down on a bar that is shaken vertically (9 mm at
  40 Hz): the inverted cloth is held up by the vibration alone (Kapitza), a limit cycle that
  is a genuine attractor; without the drive (drive_vertical: 0, or below about 6 mm) it falls,
  and above about 10.5 mm the upright cycle turns unstable (both refused by the attractor
  check). Pushed by a velocity given to every free node (out of plane y, vertical z) at four
  phases of the drive (R* is the minimum over them); robust = back on the quiet upright cycle
  (top row, phase-aligned). Failures: falling below the bar (flipped), over-stretching a
  spring (torn), or still fluttering around upright at t_max (timeout: the chaotic flutter,
  with a subharmonic at half the drive frequency, that strong pushes end in).
system:
  type: cloth
  dt: 0.000625 # measured: the largest dt keeping every label of a dt 0.0003125 reference at the defaults and
               # the corners of P, at all four phases (0.00125 changes 2 of 256 labels at drive 8 mm, drag 0.05;
               # bench/dt_study.py, docs/ode_systems.md); tighten it with system.refine: n
  t_max: 5.0     # s: recoveries take at most 3.4 s (on a 9 x 9 grid at the defaults and the slowest corner)
  settings:
    rows: 4
    cols: 4
    spacing: 0.1          # m
    node_mass: 0.01       # kg
    stiffness: 2000.0     # N/m: the springs' modes well above the 251 rad/s drive
    spring_damping: 0.5   # N s/m: damps the spring modes the drive would otherwise excite
    drag: 0.1             # N s/m
    gravity: 9.81
    drive_amplitude: 0.0  # m, horizontal
    drive_vertical: 0.009 # m: a w = 2.3 m/s (stable from about 6 mm to 10.5 mm at 40 Hz)
    start: up
attractor:
  type: limit_cycle
  period: 0.025           # s: the drive, 40 Hz
  coordinates: [x_3_0, y_3_0, z_3_0, x_3_1, y_3_1, z_3_1, x_3_2, y_3_2, z_3_2, x_3_3, y_3_3, z_3_3]
  eps: 0.002
  window: 1.0
  settle_time: 5.0
  # mean top-row positions over a period when standing up (0.3 m above the bar)
  expected: [0.0, 0.0, 0.3, 0.1, 0.0, 0.3, 0.2, 0.0, 0.3, 0.3, 0.0, 0.3]
  expected_tolerance: 0.03
  phases: [0.0, 0.25, 0.5, 0.75]   # disturbed at each; R* is the minimum over them
failure:
  flip_height: 0.0
  max_strain: 0.5
disturbances:
  - {name: push_y, kind: push_y, lower: -1.0, upper: 1.0, unit: m/s}
  - {name: push_z, kind: push_z, lower: -1.0, upper: 1.0, unit: m/s}
parameters:
  - {name: drive_vertical, lower: 0.008, upper: 0.010, default: 0.009, unit: m}
  - {name: drag, lower: 0.05, upper: 0.2, default: 0.1, unit: N s/m}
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
  decimation: 64
