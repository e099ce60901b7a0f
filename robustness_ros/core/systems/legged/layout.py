"""Which joint and link of a legged robot's URDF plays which part, the same for every engine:
each leg's abduction, hip and knee joint and its foot, the standing pose the PD servos hold,
the links allowed to touch the ground and the joints a ``joint_torque`` disturbance acts on.

- ``system.settings.joints`` names the joints of each role (``abduction``, ``hip``, ``knee``) by a
  list of names or one regular expression (matched against the whole name); without it, the
  roles follow the URDF's tree: along every leg the first actuated joint below the trunk is the
  abduction, the second the hip, the third the knee.
- The standing pose: ``abduction_angle`` (rad, outward: the angle whose sign spreads every foot
  away from the body's middle, whatever each joint's axis), and either ``hip_angle`` and
  ``knee_angle`` (rad, the URDF joints' own angles, the same for every leg) or a stance:
  ``stance_height`` (m, the foot's frame below the hip joint) and ``toe_offset`` (m, the foot
  ahead of the hip, 0: under it), solved per leg from the URDF's kinematics with the angles as
  the starting guess (they choose how the knee bends). ``pose`` (name or regular expression ->
  rad) fixes the angle of any other joint or overrides a role's.
- Feet (``foot_links``): by default every link below a knee (lower legs and toes).
- ``torque_joints``: by default the knees.

Every error names the setting and lists what the URDF has.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...model.options import ExperimentError
from .kinematics import UrdfTree, solve_leg

ROLES = ("abduction", "hip", "knee")


@dataclass(frozen=True)
class Leg:
    """One leg: its joints by role (``abduction`` may be None), the link at its end (``foot``)
    and the sign that makes a positive ``abduction_angle`` spread the foot outward."""

    abduction: str | None
    hip: str
    knee: str
    foot: str
    outward: float


def _select(pattern, names: Sequence[str], where: str) -> list[str]:
    """The ``names`` a setting selects: a list of exact names or one regular expression."""
    if isinstance(pattern, str):
        try:
            regex = re.compile(pattern)
        except re.error as exc:
            raise ExperimentError(f"{where}: {pattern!r} is not a regular expression ({exc})") from None
        found = [n for n in names if regex.fullmatch(n)]
        if not found:
            raise ExperimentError(f"{where}: {pattern!r} matches none of {list(names)}")
        return found
    if not isinstance(pattern, list) or not all(isinstance(p, str) for p in pattern):
        raise ExperimentError(f"{where}: expected a list of names or a regular expression, got {pattern!r}")
    unknown = [p for p in pattern if p not in names]
    if unknown:
        raise ExperimentError(f"{where}: unknown name(s) {unknown}; the URDF has {list(names)}")
    return list(pattern)


def assign_roles(tree: UrdfTree, joints: Mapping | None) -> dict[str, str]:
    """Actuated joint -> role, from ``system.settings.joints`` or (None) the tree's depth."""
    actuated = tree.actuated
    roles: dict[str, str] = {}
    if joints is None:
        for name in actuated:
            depth = tree.actuated_depth(name)
            if depth < len(ROLES):
                roles[name] = ROLES[depth]
        return roles
    for role, pattern in joints.items():
        where = f"system.settings.joints.{role}"
        if role not in ROLES:
            raise ExperimentError(f"{where}: unknown role {role!r}; roles: {list(ROLES)}")
        for name in _select(pattern, actuated, where):
            if name in roles:
                raise ExperimentError(f"{where}: joint {name!r} is already a {roles[name]} joint")
            roles[name] = role
    return roles


def find_legs(tree: UrdfTree, roles: Mapping[str, str], hip_angle: float = 0.0, knee_angle: float = 0.0) -> list[Leg]:
    """One leg per knee: the nearest hip and abduction joints above it, the leaf link below it;
    outward is judged with the leg at ``hip_angle``, ``knee_angle``."""
    legs = []
    for knee in (n for n in tree.actuated if roles.get(n) == "knee"):
        above = [j.name for j in tree.chain(tree.joints[knee].parent) if j.actuated]
        hips = [n for n in above if roles.get(n) == "hip"]
        if not hips:
            raise ExperimentError(f"system.settings.joints: knee {knee!r} has no hip joint above it "
                                  f"(actuated joints above it: {above})")
        abductions = [n for n in above if roles.get(n) == "abduction"]
        leaves = tree.leaves(tree.joints[knee].child)
        foot = leaves[0] if len(leaves) == 1 else None
        abduction = abductions[-1] if abductions else None
        bent = {hips[-1]: hip_angle, knee: knee_angle}
        legs.append(Leg(abduction, hips[-1], knee, foot, _outward(tree, abduction, foot or tree.joints[knee].child,
                                                                  bent)))
    if not legs:
        raise ExperimentError(f"system.settings.joints: no knee joint found; actuated joints: {tree.actuated} "
                              "(name the roles abduction, hip, knee)")
    return legs


def _outward(tree: UrdfTree, abduction: str | None, foot: str, q: Mapping[str, float]) -> float:
    """+1 or -1: the sign of an abduction angle that moves ``foot`` away from the body's middle
    (the leg bent as ``q``)."""
    if abduction is None:
        return 1.0
    side = tree.position(tree.joints[abduction].child, q)[1]
    moved = tree.position(foot, {**q, abduction: 1e-3})[1] - tree.position(foot, q)[1]
    return -1.0 if side * moved < 0 else 1.0


@dataclass(frozen=True)
class LeggedLayout:
    """The parts of a loaded legged robot: ``joint_names`` (actuated, in the engine's order),
    ``link_names`` (every link but the base), each joint's role, the ``legs``, the fixed angles
    of ``pose``, the ``foot_links`` and the 0/1 ``torque_mask`` over the joints."""

    tree: UrdfTree
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    roles: Mapping[str, str]
    legs: tuple[Leg, ...]
    fixed: Mapping[str, float]
    foot_links: tuple[str, ...]
    torque_mask: np.ndarray

    @classmethod
    def from_urdf(cls, tree: UrdfTree, joint_names: Sequence[str], link_names: Sequence[str],
                  settings: Mapping) -> LeggedLayout:
        """The layout of ``tree`` as an engine loaded it (its ``joint_names`` and ``link_names``),
        from the ``system.settings`` ``joints``, ``pose``, ``foot_links`` and ``torque_joints``."""
        joints = settings.get("joints")
        roles = assign_roles(tree, joints)
        legs = tuple(find_legs(tree, roles, settings.get("hip_angle") or 0.0, settings.get("knee_angle") or 0.0))
        fixed: dict[str, float] = {}
        for pattern, angle in (settings.get("pose") or {}).items():
            where = f"system.settings.pose.{pattern}"
            if isinstance(angle, bool) or not isinstance(angle, (int, float)):
                raise ExperimentError(f"{where}: expected an angle (rad), got {angle!r}")
            for name in _select(pattern, tree.actuated, where):
                fixed[name] = float(angle)
        in_legs = {n for leg in legs for n in (leg.abduction, leg.hip, leg.knee)}
        stray = [n for n in roles if n not in in_legs and n not in fixed]
        if stray:
            raise ExperimentError(f"system.settings.joints: joint(s) {stray} belong to no leg (a leg is a knee with "
                                  "a hip above it); give them an angle in system.settings.pose")
        missing = [n for n in joint_names if n not in roles and n not in fixed]
        if missing:
            raise ExperimentError(f"system.settings.pose: actuated joint(s) {missing} have no role (abduction, hip, "
                                  "knee) and no angle; give them one in system.settings.pose or name the roles in "
                                  "system.settings.joints")
        feet = settings.get("foot_links")
        if feet is None:
            feet = [n for leg in legs for n in tree.subtree(tree.joints[leg.knee].child)]
        unknown = [n for n in feet if n not in link_names]
        if unknown:
            raise ExperimentError(f"system.settings.foot_links: unknown link(s) {unknown}; links: {list(link_names)}")
        torque_joints = settings.get("torque_joints")
        if torque_joints is None:
            torque_joints = [leg.knee for leg in legs]
        unknown = [j for j in torque_joints if j not in joint_names]
        if unknown:
            raise ExperimentError(f"system.settings.torque_joints: unknown joint(s) {unknown}; "
                                  f"joints: {list(joint_names)}")
        mask = np.array([n in torque_joints for n in joint_names], dtype=float)
        return cls(tree, tuple(joint_names), tuple(link_names), roles, legs, fixed, tuple(feet), mask)

    @property
    def feet(self) -> tuple[str, ...]:
        """The link at the end of each leg (the point a stance places)."""
        return tuple(leg.foot for leg in self.legs if leg.foot is not None)

    def angles(self, values: Mapping[str, float]) -> dict[str, float]:
        """The standing pose (rad per joint name) of the design ``values``: ``abduction_angle``
        and either ``hip_angle``/``knee_angle`` or, when ``stance_height`` is not None, the
        stance solved per leg (``toe_offset``). An unreachable stance or a pose outside a
        joint's limits raises :class:`ExperimentError` naming the setting."""
        q: dict[str, float] = {}
        stance = values.get("stance_height")
        for leg in self.legs:
            if leg.abduction is not None:
                q[leg.abduction] = leg.outward * values["abduction_angle"]
            q[leg.hip], q[leg.knee] = values["hip_angle"], values["knee_angle"]
            if stance is not None:
                if leg.foot is None:
                    raise ExperimentError(f"system.settings.stance_height: the leg of knee {leg.knee!r} ends in "
                                          f"several links {self.tree.leaves(self.tree.joints[leg.knee].child)}; "
                                          "give hip_angle and knee_angle instead")
                solved = solve_leg(self.tree, leg.foot, leg.hip, leg.knee, q, values["toe_offset"], stance)
                if solved is None:
                    raise ExperimentError(f"system.settings.stance_height: the foot {leg.foot!r} cannot reach "
                                          f"{stance} m below its hip at toe_offset {values['toe_offset']} m")
                q[leg.hip], q[leg.knee] = solved
        q.update(self.fixed)
        for name, angle in q.items():
            joint = self.tree.joints[name]
            if not joint.within_limits(angle):
                role = self.roles.get(name)
                field = "pose" if name in self.fixed else (
                    "stance_height" if stance is not None and role in ("hip", "knee") else f"{role}_angle")
                raise ExperimentError(f"system.settings.{field}: joint {name!r} would stand at {angle:.4f} rad, "
                                      f"outside its URDF limits [{joint.lower}, {joint.upper}]")
        return q

    def target(self, values: Mapping[str, float]) -> np.ndarray:
        """The standing pose (rad, in :attr:`joint_names` order) of the design ``values``."""
        q = self.angles(values)
        return np.array([q.get(n, 0.0) for n in self.joint_names], dtype=float)
