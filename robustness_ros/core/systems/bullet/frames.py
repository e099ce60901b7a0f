"""The link frames of a pybullet body as a TF tree: what a log's ``/tf`` and a viewer need.

pybullet reports the base's *centre of mass* pose and, for each link, the pose of its URDF
link frame (``getLinkState(..., computeForwardKinematics=True)``, entries 4 and 5). A viewer
places a URDF's meshes in the link frames, so :class:`LinkFrames` reads those (the base's
from its centre of mass and its local inertial frame) and ``to_parent_frames`` turns
their world poses into each link's pose in its parent's frame, the transforms
robot_state_publisher would publish (the base link's parent is ``world``).

Poses are ``(x, y, z, qx, qy, qz, qw)`` rows, quaternions in pybullet's (and ROS's) order
(:mod:`robustness_ros.core.model.frames`).
"""

from __future__ import annotations

import numpy as np

from ...model.frames import WORLD, inverse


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
        base = inverse(np.array([*pos, *orn]))  # the URDF base frame in the base's inertial frame
        identity = np.allclose(base, [0, 0, 0, 0, 0, 0, 1])
        self._base_offset = None if identity else (tuple(base[:3]), tuple(base[3:]))

    def world_poses(self) -> list[tuple]:
        """World poses of every link frame now, one ``(x, y, z, qx, qy, qz, qw)`` tuple per
        link (plain tuples: this runs at every recorded step, ~15 us for the Laikago)."""
        c = self.client
        pos, orn = c.getBasePositionAndOrientation(self.body)
        if self._base_offset is not None:
            pos, orn = c.multiplyTransforms(pos, orn, *self._base_offset)
        rows = [pos + orn]
        if self._joints:
            rows += [state[4] + state[5]
                     for state in c.getLinkStates(self.body, self._joints, computeForwardKinematics=True)]
        return rows
