name: van_der_pol
description: >
  Time-reversed Van der Pol oscillator, x'' = -mu (1 - x^2) x' - x: the origin is a stable
  focus whose basin is bounded by an unstable limit cycle (the Van der Pol cycle mirrored
  x' -> -x'). Disturbed by position and velocity offsets of the origin; robust = back at the
  origin; pushed past the cycle, the state runs away (diverged: |x| or |x'| > 10). R* is the
  distance from the origin to the cycle in normalised units (0.5106 at mu = 1, from the
  forward oscillator's cycle). The forward oscillator, whose R* is a workspace radius, is
  van_der_pol_workspace.
system:
  type: van_der_pol_reversed
  dt: 0.1    # measured: every candidate from 0.00125 to 0.1 gives the labels of a dt 0.001 reference at the
             # defaults and the corners of P (bench/dt_study.py, docs/ode_systems.md); tighten it with
             # system.refine: n (dt / n)
  t_max: 40.0     # s: slow enough for the least damped origin (mu 0.5: decay rate 0.25 / s)
  settings:
    mu: 1.0
    initial_position: 0.0
attractor:
  type: fixed_point
  eps: 0.02
  window: 1.0
  settle_time: 10.0
  expected: [0.0, 0.0]
  expected_tolerance: 0.01
failure:
  divergence: 10.0
disturbances:
  - {name: position, kind: initial_position, lower: -3.0, upper: 3.0}
  - {name: velocity, kind: initial_velocity, lower: -3.0, upper: 3.0}
parameters:
  - {name: mu, lower: 0.5, upper: 3.0, default: 1.0}
minrad:
  samples: 32
  iterations: 8
  max_radius: 1.0
  seed: 0
optimize:
  method: grid
  budget: 20
  resolution: 8
log:
  mode: all
  decimation: 1
