"""The link frames of a pybullet body as a TF tree: what a log's ``/tf`` and a viewer need.

pybullet reports the base's *centre of mass* pose and, for each link, the pose of its URDF
link frame (``getLinkState(..., computeForwardKinematics=True)``, entries 4 and 5). A viewer
places a URDF's meshes in the link frames, so :class:`LinkFrames` reads those (the base's
from its centre of mass and its local inertial frame) and :func:`to_parent_frames` turns
their world poses into each link's pose in its parent's frame, the transforms
robot_state_publisher would publish (the base link's parent is ``world``).

Poses are ``(x, y, z, qx, qy, qz, qw)`` rows, quaternions in pybullet's (and ROS's) order.
"""

from __future__ import annotations

import numpy as np

WORLD = "world"


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of (..., 4) quaternions (x, y, z, w)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors rotated by (..., 4) unit quaternions."""
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose ``a * b``: ``b`` given in the frame ``a`` places (both (..., 7))."""
    return np.concatenate([a[..., :3] + rotate(a[..., 3:], b[..., :3]), quat_multiply(a[..., 3:], b[..., 3:])], -1)


def inverse(a: np.ndarray) -> np.ndarray:
    q = quat_conjugate(a[..., 3:])
    return np.concatenate([-rotate(q, a[..., :3]), q], -1)


def to_parent_frames(world: np.ndarray, parents: list[int]) -> np.ndarray:
    """(T, L, 7) world poses of links -> each link's pose in its parent's frame; ``parents``
    holds each link's parent index (-1: the world)."""
    out = world.copy()
    for i, p in enumerate(parents):
        if p >= 0:
            out[:, i] = compose(inverse(world[:, p]), world[:, i])
    return out


def world_frames(relative: np.ndarray, parents: list[int]) -> np.ndarray:
    """The inverse of :func:`to_parent_frames` (parents listed before their children)."""
    out = relative.copy()
    for i, p in enumerate(parents):
        if p >= 0:
            out[:, i] = compose(out[:, p], relative[:, i])
    return out


class LinkFrames:
    """Reads the URDF link frames of one body: :attr:`links` (base link first),
    :attr:`parents` (indices into :attr:`links`, -1 for the world) and :attr:`parent_names`."""

    def __init__(self, client, body: int):
        self.client = client
        self.body = body
        n = client.getNumJoints(body)
        info = [client.getJointInfo(body, j) for j in range(n)]
        self.links = [client.getBodyInfo(body)[0].decode(), *(i[12].decode() for i in info)]
        self.parents = [-1, *(i[16] + 1 for i in info)]  # pybullet's parent link index, -1 = the base
        self.parent_names = [WORLD if p < 0 else self.links[p] for p in self.parents]
        self._joints = list(range(n))
        pos, orn = client.getDynamicsInfo(body, -1)[3:5]
        self._base_from_com = inverse(np.array([*pos, *orn]))  # URDF base frame in the inertial frame

    def world_poses(self) -> np.ndarray:
        """(L, 7) world poses of every link frame now."""
        c = self.client
        pos, orn = c.getBasePositionAndOrientation(self.body)
        rows = [compose(np.array([*pos, *orn]), self._base_from_com)]
        if self._joints:
            for state in c.getLinkStates(self.body, self._joints, computeForwardKinematics=True):
                rows.append(np.array([*state[4], *state[5]]))
        return np.array(rows)
