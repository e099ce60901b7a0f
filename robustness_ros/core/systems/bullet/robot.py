"""An articulated body in a :class:`BulletWorld`: joint lookup, state read-out and the
dynamics changes that must be re-applied after every restoreState.

State read-out gives the generalized coordinates the framework talks about: base pose
``(x, y, z, qx, qy, qz, qw)`` and twist ``(vx, vy, vz, wx, wy, wz)`` for a floating base,
joint positions, velocities and torques for the actuated (revolute/prismatic) joints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet

from .frames import LinkFrames
from .world import BulletWorld

ACTUATED = (pybullet.JOINT_REVOLUTE, pybullet.JOINT_PRISMATIC)


@dataclass
class Dynamics:
    """Per-link dynamics overrides (changeDynamics); ``None`` keeps the URDF value.

    ``masses`` maps link index (-1 is the base) to mass in kg; inertia is scaled with the
    mass so the link keeps its shape. ``lateral_friction`` applies to ``friction_links``.
    """

    masses: dict[int, float] = field(default_factory=dict)
    joint_damping: float | None = None
    lateral_friction: float | None = None
    friction_links: tuple[int, ...] = ()
    linear_damping: float | None = None
    angular_damping: float | None = None


class Robot:
    """A loaded URDF body and its actuated joints."""

    def __init__(self, world: BulletWorld, body: int):
        self.world = world
        self.client = world.client
        self.body = body
        info = [self.client.getJointInfo(body, j) for j in range(self.client.getNumJoints(body))]
        self.base_name = self.client.getBodyInfo(body)[0].decode()
        self.link_names = [i[12].decode() for i in info]
        self.joints = [i[0] for i in info if i[2] in ACTUATED]
        self.joint_names = [info[j][1].decode() for j in self.joints]
        self.joint_axes = [np.array(info[j][13]) for j in self.joints]
        self._urdf_mass = {-1: self.client.getDynamicsInfo(body, -1)[0]}
        self._urdf_inertia = {-1: np.array(self.client.getDynamicsInfo(body, -1)[2])}
        for j in range(len(info)):
            d = self.client.getDynamicsInfo(body, j)
            self._urdf_mass[j] = d[0]
            self._urdf_inertia[j] = np.array(d[2])
        self.dynamics = Dynamics()
        self.frames = LinkFrames(self.client, body)  # link frames for TF (logs, viewers)

    # ---- lookup ---------------------------------------------------------------------

    def links_named(self, predicate) -> tuple[int, ...]:
        return tuple(i for i, n in enumerate(self.link_names) if predicate(n))

    def urdf_mass(self, link: int = -1) -> float:
        return self._urdf_mass[link]

    @property
    def total_mass(self) -> float:
        return sum(self.dynamics.masses.get(link, m) for link, m in self._urdf_mass.items())

    # ---- dynamics -------------------------------------------------------------------

    def set_dynamics(self, dynamics: Dynamics) -> None:
        self.dynamics = dynamics
        self.apply_dynamics()

    def apply_dynamics(self) -> None:
        """Push :attr:`dynamics` into the world (call after every restoreState)."""
        c, d = self.client, self.dynamics
        for link, mass in d.masses.items():
            scale = mass / self._urdf_mass[link] if self._urdf_mass[link] > 0 else 1.0
            c.changeDynamics(self.body, link, mass=mass, localInertiaDiagonal=list(self._urdf_inertia[link] * scale))
        extra = {}
        if d.linear_damping is not None:
            extra["linearDamping"] = d.linear_damping
        if d.angular_damping is not None:
            extra["angularDamping"] = d.angular_damping
        if extra:
            for link in range(-1, len(self.link_names)):
                c.changeDynamics(self.body, link, **extra)
        if d.joint_damping is not None:
            for j in self.joints:
                c.changeDynamics(self.body, j, jointDamping=d.joint_damping)
        if d.lateral_friction is not None:
            for link in d.friction_links:
                c.changeDynamics(self.body, link, lateralFriction=d.lateral_friction)

    # ---- state ----------------------------------------------------------------------

    def set_joint_positions(self, q, qd=None) -> None:
        qd = np.zeros(len(self.joints)) if qd is None else qd
        for j, qi, vi in zip(self.joints, q, qd, strict=True):
            self.client.resetJointState(self.body, j, float(qi), float(vi))

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities and applied motor torques of the actuated joints."""
        states = self.client.getJointStates(self.body, self.joints)
        q = np.array([s[0] for s in states])
        qd = np.array([s[1] for s in states])
        tau = np.array([s[3] for s in states])
        return q, qd, tau

    def base_pose(self) -> np.ndarray:
        pos, orn = self.client.getBasePositionAndOrientation(self.body)
        return np.array(pos + orn)

    def base_twist(self) -> np.ndarray:
        lin, ang = self.client.getBaseVelocity(self.body)
        return np.array(lin + ang)

    def lowest_point(self) -> float:
        """Lowest z of any link's axis-aligned bounding box."""
        return min(self.client.getAABB(self.body, link)[0][2] for link in range(-1, len(self.link_names)))

    def place_on_ground(self, xy=(0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0), clearance: float = 1e-3) -> None:
        """Move the base so the lowest link is ``clearance`` above z = 0, at rest."""
        c = self.client
        c.resetBasePositionAndOrientation(self.body, [xy[0], xy[1], 1.0], list(orientation))
        z = 1.0 - self.lowest_point() + clearance
        c.resetBasePositionAndOrientation(self.body, [xy[0], xy[1], z], list(orientation))
        c.resetBaseVelocity(self.body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
