"""A robot's URDF as a kinematic tree, engine-neutral: links and their masses, joints with their
origins, axes and limits, and the forward kinematics of any link in the root link's frame.

The legged layer uses it before any engine loads the robot: to find each leg (abduction, hip
and knee joints and the foot at its end, :mod:`.layout`), to place a foot where the stance asks
(:func:`solve_leg`, two-joint inverse kinematics by Newton's method), and to check joint and
link names against the file. Only top-level ``<joint>`` elements are joints (a
``<transmission>`` also names joints).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ACTUATED = ("revolute", "continuous", "prismatic")


def _floats(text: str | None, n: int = 3) -> np.ndarray:
    return np.array([float(v) for v in text.split()], dtype=float) if text else np.zeros(n)


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis rotation ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rotation_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def transform(rotation: np.ndarray, translation) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>``: its ``origin`` (4x4, the joint frame in the parent link's frame), unit
    ``axis`` and limits (None: unlimited, as a continuous joint)."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float | None
    upper: float | None

    @property
    def actuated(self) -> bool:
        return self.type in ACTUATED

    def motion(self, q: float) -> np.ndarray:
        """The child frame in the joint frame at position ``q`` (rad or m)."""
        if self.type in ("revolute", "continuous"):
            return transform(rotation_axis(self.axis, q), np.zeros(3))
        if self.type == "prismatic":
            return transform(np.eye(3), self.axis * q)
        return np.eye(4)

    def within_limits(self, q: float, slack: float = 1e-9) -> bool:
        return (self.lower is None or q >= self.lower - slack) and (self.upper is None or q <= self.upper + slack)


class UrdfTree:
    """The kinematic tree of a URDF: :attr:`root` link, :attr:`links` (name -> mass in kg, None
    without ``<inertial>``), each link's centre of mass :attr:`coms` (in its frame),
    :attr:`joints` (name -> :class:`UrdfJoint`, document order)."""

    def __init__(self, links: Mapping[str, float | None], joints: list[UrdfJoint], source: str = "",
                 coms: Mapping[str, np.ndarray] | None = None):
        self.source = source
        self.links = dict(links)
        self.coms = {name: np.zeros(3) for name in self.links} | dict(coms or {})
        self.joints = {j.name: j for j in joints}
        self.parent_joint = {j.child: j for j in joints}
        self.child_joints: dict[str, list[UrdfJoint]] = {name: [] for name in self.links}
        for j in joints:
            for link in (j.parent, j.child):
                if link not in self.links:
                    raise ValueError(f"{source}: joint {j.name!r} names link {link!r}, which the URDF does not have")
            self.child_joints[j.parent].append(j)
        roots = [name for name in self.links if name not in self.parent_joint]
        if len(roots) != 1:
            raise ValueError(f"{source}: expected one root link, found {roots}")
        self.root = roots[0]

    @classmethod
    def read(cls, path: str | Path, text: str | None = None) -> UrdfTree:
        """Parse the URDF at ``path`` (or its ``text``)."""
        root = ET.fromstring(text if text is not None else Path(path).read_text())
        links, coms = {}, {}
        for link in root.findall("link"):
            mass = link.find("inertial/mass")
            links[link.get("name")] = float(mass.get("value")) if mass is not None else None
            origin = link.find("inertial/origin")
            coms[link.get("name")] = _floats(origin.get("xyz") if origin is not None else None)
        joints = []
        for j in root.findall("joint"):
            origin = j.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None)
            rpy = _floats(origin.get("rpy") if origin is not None else None)
            axis_el = j.find("axis")
            axis = _floats(axis_el.get("xyz"), 3) if axis_el is not None else np.array([1.0, 0.0, 0.0])
            axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 0 else np.array([1.0, 0.0, 0.0])
            limit = j.find("limit")
            kind = j.get("type")
            lower = upper = None
            if kind in ("revolute", "prismatic") and limit is not None and "lower" in limit.attrib:
                lower, upper = float(limit.get("lower")), float(limit.get("upper", "0"))
                if lower > upper:    # pybullet and MuJoCo treat such a joint as unlimited
                    lower = upper = None
            joints.append(UrdfJoint(j.get("name"), kind, j.find("parent").get("link"), j.find("child").get("link"),
                                    transform(rotation_rpy(*rpy), xyz), axis, lower, upper))
        return cls(links, joints, str(path), coms)

    # ---- structure ------------------------------------------------------------------

    @property
    def actuated(self) -> list[str]:
        """Actuated joint names (revolute, continuous, prismatic), document order."""
        return [j.name for j in self.joints.values() if j.actuated]

    def chain(self, link: str) -> list[UrdfJoint]:
        """The joints from the root down to ``link``."""
        out = []
        while link in self.parent_joint:
            joint = self.parent_joint[link]
            out.append(joint)
            link = joint.parent
        return out[::-1]

    def actuated_depth(self, joint: str) -> int:
        """How many actuated joints lie between the root and ``joint`` (0: the first of its chain)."""
        return sum(j.actuated for j in self.chain(self.joints[joint].parent))

    def subtree(self, link: str) -> list[str]:
        """``link`` and every link below it."""
        out, todo = [], [link]
        while todo:
            name = todo.pop()
            out.append(name)
            todo.extend(j.child for j in self.child_joints[name])
        return out

    def leaves(self, link: str) -> list[str]:
        """The links below (or at) ``link`` that have no children."""
        return [name for name in self.subtree(link) if not self.child_joints[name]]

    # ---- kinematics -----------------------------------------------------------------

    def pose(self, link: str, q: Mapping[str, float]) -> np.ndarray:
        """The 4x4 pose of ``link``'s frame in the root link's frame at joint positions ``q``
        (missing joints at 0)."""
        out = np.eye(4)
        for joint in self.chain(link):
            out = out @ joint.origin @ joint.motion(q.get(joint.name, 0.0))
        return out

    def position(self, link: str, q: Mapping[str, float]) -> np.ndarray:
        return self.pose(link, q)[:3, 3]

    def inertia_about(self, joint: str) -> float:
        """kg m^2: the links below ``joint`` as point masses at their centres of mass, about its
        axis (a lower bound of what the joint's servo moves; their own inertia is left out)."""
        j = self.joints[joint]
        frame = self.pose(j.child, {})
        axis, point = frame[:3, :3] @ j.axis, frame[:3, 3]
        total = 0.0
        for link in self.subtree(j.child):
            r = (self.pose(link, {}) @ np.append(self.coms[link], 1.0))[:3] - point
            total += (self.links[link] or 0.0) * float(r @ r - (r @ axis) ** 2)
        return total


def solve_leg(tree: UrdfTree, foot: str, hip: str, knee: str, q: Mapping[str, float], offset: float, height: float,
              tolerance: float = 1e-10, iterations: int = 60) -> tuple[float, float] | None:
    """Hip and knee positions that put ``foot``'s frame ``offset`` m ahead of (x) and ``height`` m
    below (z) the hip joint, in the root frame; Newton's method from ``q[hip]``, ``q[knee]``
    (which selects the leg's bending). None when it does not converge (out of reach)."""
    q = dict(q)
    hip_point = tree.position(tree.joints[hip].child, q)

    def residual(x: np.ndarray) -> np.ndarray:
        q[hip], q[knee] = x
        p = tree.position(foot, q)
        return np.array([p[0] - hip_point[0] - offset, hip_point[2] - p[2] - height])

    x = np.array([q.get(hip, 0.0), q.get(knee, 0.0)], dtype=float)
    for _ in range(iterations):
        r = residual(x)
        if np.abs(r).max() < tolerance:
            return float(x[0]), float(x[1])
        h = 1e-7
        jac = np.column_stack([(residual(x + h * e) - r) / h for e in np.eye(2)])
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]
        norm = np.abs(step).max()
        x = x + (step if norm < 0.3 else step * 0.3 / norm)
    return None
