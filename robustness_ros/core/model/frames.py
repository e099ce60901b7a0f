"""Poses and TF trees as numpy arrays: ``(..., 7)`` rows ``(x, y, z, qx, qy, qz, qw)``.

The link frames a trajectory records (:class:`~.system.Trajectory`) are a tree: each link's
pose in its parent's frame, the base link's in ``world``. :func:`to_parent_frames` and
:func:`world_frames` convert between that and world poses; used by the pybullet systems
(recording), the log plots (drawing the robot) and the tests.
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
    holds each link's parent index (-1: the world). One vectorised step for all links."""
    parents = np.asarray(parents)
    rooted = parents < 0
    out = compose(inverse(world[:, np.where(rooted, 0, parents)]), world)
    out[:, rooted] = world[:, rooted]
    return out


def world_frames(relative: np.ndarray, parents: list[int]) -> np.ndarray:
    """The inverse of :func:`to_parent_frames` (parents listed before their children)."""
    out = relative.copy()
    for i, p in enumerate(parents):
        if p >= 0:
            out[:, i] = compose(out[:, p], relative[:, i])
    return out


def parent_indices(links: list[str], parents: list[str]) -> list[int]:
    """Each link's parent as an index into ``links`` (-1 for a frame outside them, the world)."""
    index = {name: i for i, name in enumerate(links)}
    return [index.get(p, -1) for p in parents]
