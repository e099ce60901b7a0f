name: van_der_pol_workspace
description: >
  Van der Pol oscillator (autonomous limit cycle), disturbed by position and velocity offsets
  at phase 0 (a return to the section x = 0, x' > 0). Convergence is the set distance to the
  cycle (a disturbance shifts the phase for good). The cycle attracts the whole plane except
  the unstable origin, so R* here is a workspace radius, not a basin's: failure is leaving the
  workspace |x| > 2.5 (or not returning within t_max, for states pushed next to the origin).
  For a basin with a real boundary see van_der_pol (the time-reversed oscillator).
system:
  type: van_der_pol
  dt: 0.01   # measured: the largest dt keeping every label of a dt 0.001 reference at the defaults and
             # the corners of P (0.02 changes labels at mu = 0.2; bench/dt_study.py, docs/ode_systems.md);
             # tighten it with system.refine: n (dt / n)
  t_max: 20.0
  settings:
    mu: 1.0
attractor:
  type: limit_cycle
  period: 6.66      # s, nominal (the period measured on the Poincare section is used)
  coordinates: [x, x_dot]
  eps: 0.02
  window: 1.0
  settle_time: 60.0
failure:
  max_position: 2.5
disturbances:
  - {name: position, kind: initial_position, lower: -3.0, upper: 3.0}
  - {name: velocity, kind: initial_velocity, lower: -3.0, upper: 3.0}
parameters:
  - {name: mu, lower: 0.2, upper: 3.0, default: 1.0}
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
  decimation: 5
