"""A starting experiment file for a legged robot, written from its URDF alone
(``robustness new-experiment --urdf PATH``).

What the URDF says is written as found: the trunk (root link), each leg's abduction, hip and
knee joint (by the tree's depth, :func:`~.layout.assign_roles`), the feet (every link below a
knee), the mass and the joints' effort limits. What it cannot say is guessed and marked so in
the file: a standing pose (each foot under its hip at 3/4 of the leg's reach, the knee bent
backwards, solved from the URDF's kinematics), PD gains that scale with the mass, push bounds
of twice the robot's weight, the parameter bounds, the standing trunk height
(``attractor.expected``) and the fall height. The user checks the guess by running it
(``robustness minrad FILE``: a robot settled away from ``attractor.expected`` is a warning
naming the state found) and adjusts.
"""

from __future__ import annotations

import json

import numpy as np

from ...model.options import ExperimentError
from .kinematics import UrdfTree, solve_leg
from .layout import Leg, assign_roles, find_legs

GRAVITY = 9.81


def standing_guess(tree: UrdfTree, leg: Leg, reach_fraction: float = 0.75) -> tuple[float, float, float]:
    """``(hip_angle, knee_angle, stance_height)``: ``leg``'s foot under its hip at
    ``reach_fraction`` of its longest reach, the knee joint behind the hip, within the limits."""
    hip, knee = tree.joints[leg.hip], tree.joints[leg.knee]

    def span(joint):
        return np.linspace(joint.lower if joint.lower is not None else -np.pi,
                           joint.upper if joint.upper is not None else np.pi, 49)

    hip_point = tree.position(hip.child, {})
    best, reach = None, 0.0
    for a in span(hip):
        for b in span(knee):
            q = {leg.hip: a, leg.knee: b}
            foot = tree.position(leg.foot, q) - hip_point
            reach = max(reach, float(np.hypot(foot[0], foot[2])))
    height = reach_fraction * reach
    for a in span(hip):
        for b in span(knee):
            q = {leg.hip: a, leg.knee: b}
            foot = tree.position(leg.foot, q) - hip_point
            behind = tree.position(knee.child, q)[0] - hip_point[0] < 0
            miss = float(np.hypot(foot[0], foot[2] + height)) + (0.0 if behind else 1.0)
            if best is None or miss < best[0]:
                best = (miss, a, b)
    solved = solve_leg(tree, leg.foot, leg.hip, leg.knee, {leg.hip: best[1], leg.knee: best[2]}, 0.0, height)
    if solved is None:
        raise ExperimentError(f"{tree.source}: no standing pose found for the leg of {leg.knee!r}")
    return solved[0], solved[1], height


def _names(items) -> str:
    """A YAML flow list of names, each quoted (a joint named 8 must stay the string '8')."""
    return json.dumps(list(items))


def experiment_template(urdf: str, path: str, name: str, engine: str = "pybullet") -> str:
    """The YAML text of a starting ``system.type: legged`` experiment for the URDF at ``path``
    (named ``urdf`` in the file, as the user will load it)."""
    tree = UrdfTree.read(path)
    legs = find_legs(tree, assign_roles(tree, None))
    if any(leg.foot is None for leg in legs):
        raise ExperimentError(f"{urdf}: a leg ends in several links; name system.settings.foot_links by hand")
    hip_angle, knee_angle, height = standing_guess(tree, legs[0])
    mass = sum(m or 0.0 for m in tree.links.values())
    hip_z = float(tree.position(tree.joints[legs[0].hip].child, {})[2])
    roles = {role: [leg_joint for leg in legs for leg_joint in [getattr(leg, role)] if leg_joint] for role in
             ("abduction", "hip", "knee")}
    feet = [n for leg in legs for n in tree.subtree(tree.joints[leg.knee].child)]
    efforts = _efforts(path, [leg.hip for leg in legs] + [leg.knee for leg in legs])
    max_force = min(efforts) if efforts else round(0.5 * mass * GRAVITY * height, 1)
    kp = round(12.0 * mass, -1) or 10.0
    # the explicit PD is stable while kd dt / I < 2 for the lightest moved inertia: keep it at 1 at most
    dt = 0.002
    inertia = min(tree.inertia_about(leg.knee) for leg in legs)
    kd = min(kp / 50.0, inertia / dt)
    push = round(2.0 * mass * GRAVITY, -1)
    trunk_z = height - hip_z
    abduction = f"      abduction: {_names(roles['abduction'])}\n" if roles["abduction"] else ""
    force_note = "the URDF's smallest hip/knee effort limit" if efforts else "GUESS"
    return f"""# Written by `robustness new-experiment` from {urdf}: what the URDF says as found, the rest guessed
# (marked GUESS). Run it (`robustness minrad THIS_FILE`): it warns if the robot settles away from
# attractor.expected, naming the state found; then adjust the guesses (docs/robots.md).
name: {name}
description: >
  The robot of {urdf} ({mass:.2f} kg, {len(legs)} legs) standing under PD joint torques, pushed at the trunk
  for 0.1 s by a horizontal force (push_x, push_y). Robust = does not tip over and comes back
  upright and at rest wherever its feet ended up.
system:
  type: legged
  dt: {dt}        # s; explicit PD torques need kd dt / (the lightest leg's inertia) well below 2
  t_max: 4.0
  settings:
    engine: {engine}
    urdf: {urdf}
    trunk_link: {json.dumps(tree.root)}
    joints:          # found by the tree's depth: 1st, 2nd, 3rd actuated joint of each leg
{abduction}      hip: {_names(roles['hip'])}
      knee: {_names(roles['knee'])}
    foot_links: {_names(feet)}   # every link below a knee
    stance_height: {height:.3f}   # m, foot below the hip joint (GUESS: 3/4 of the leg's reach)
    toe_offset: 0.0        # m, foot ahead of the hip (0: under it)
    hip_angle: {hip_angle:.3f}      # rad, the stance solver's start: it picks how the knee bends (behind the hip)
    knee_angle: {knee_angle:.3f}
    abduction_angle: 0.0
    kp: {kp:.1f}          # N m/rad (GUESS: 12 x mass)
    kd: {kd:.3g}          # N m s/rad (GUESS: kp / 50, at most I_knee / dt, I_knee = {inertia:.2g} kg m^2)
    max_force: {max_force:g}     # N m, {force_note}
    recovery: upright
    push_duration: 0.1
attractor:
  type: fixed_point
  coordinates: [base_z, roll, pitch, base_vx, base_vy, base_vz]
  eps: 0.01
  window: 0.3
  settle_time: 8.0
  expected: [{trunk_z:.3f}, 0.0, 0.0, 0.0, 0.0, 0.0]   # GUESS: the trunk's height standing, level, at rest
  expected_tolerance: 0.03   # RMSE; a run whose robot settles farther away warns with the state found: copy it here
failure:
  min_base_height: {max(0.5 * trunk_z, 0.02):.3f}   # m (GUESS: half the standing trunk height)
  max_roll: 0.8
  max_pitch: 0.8
  non_foot_contact: true
disturbances:   # GUESS: twice the weight ({mass * GRAVITY:.0f} N) for 0.1 s; widen if R* >= 1
  - {{name: push_x, kind: push_x, lower: {-push:g}, upper: {push:g}, unit: N}}
  - {{name: push_y, kind: push_y, lower: {-push:g}, upper: {push:g}, unit: N}}
parameters:   # GUESS: check that every corner of this box stands
  - {{name: kp, lower: {0.5 * kp:g}, upper: {1.5 * kp:g}, default: {kp:g}, unit: N m/rad}}
  - {{name: stance_height, lower: {0.85 * height:.3f}, upper: {1.1 * height:.3f}, default: {height:.3f}, unit: m}}
  - {{name: toe_offset, lower: -0.05, upper: 0.05, default: 0.0, unit: m}}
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
"""


def _efforts(path: str, joints: list[str]) -> list[float]:
    """The URDF's ``<limit effort>`` of ``joints`` (N m), where given and positive."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    out = []
    for j in root.findall("joint"):
        limit = j.find("limit")
        if j.get("name") in joints and limit is not None and float(limit.get("effort", "0")) > 0:
            out.append(float(limit.get("effort")))
    return out
