"""The robot of a logged trial drawn from its link frames (``/tf``), with matplotlib.

No viewer runs everywhere, so this draws what Foxglove's 3D panel would show, as a stick
figure: each link frame's origin joined to its parent's, the base link's children joined
into the trunk's outline, on the ground plane, at a few instants of the trial side by side
(the first, the deciding state, and evenly spaced ones between), each from the same
camera. The poses come from the log alone (``LogFile.trajectory(k).link_transforms``), so the
picture shows what a viewer replaying the log gets.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..model.frames import parent_indices, world_frames
from ..model.system import Trajectory


def robot_snapshots(traj: Trajectory, count: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """The step indices drawn and the world poses (count, L, 7) of every link at them."""
    if traj.link_transforms is None:
        raise ValueError("the trajectory has no link frames (a robot logged with /tf is needed)")
    steps = np.unique(np.linspace(0, len(traj) - 1, count).round().astype(int))
    parents = parent_indices(traj.links, traj.link_parents)
    return steps, world_frames(traj.link_transforms[steps], parents)


def plot_robot(traj: Trajectory, out: str | Path, title: str = "", count: int = 5) -> Path:
    """Draw the robot at ``count`` instants of ``traj`` into ``out`` (PNG); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    steps, world = robot_snapshots(traj, count)
    parents = parent_indices(traj.links, traj.link_parents)
    origins = world[:, :, :3]
    lo, hi = origins.reshape(-1, 3).min(axis=0), origins.reshape(-1, 3).max(axis=0)
    centre = (lo + hi) / 2
    half = max(0.35, float(np.max(hi - lo)) / 2 + 0.05)
    trunk = [i for i, p in enumerate(parents) if p == 0]  # the base link's children: hips (or the pendulum's bob)
    around = traj.link_transforms[0, trunk, :2]  # in the base link's frame: go round the trunk, not across it
    trunk = [trunk[i] for i in np.argsort(np.arctan2(around[:, 1], around[:, 0]))]
    fig = plt.figure(figsize=(3.0 * len(steps), 3.6))
    for n, (k, pts) in enumerate(zip(steps, origins, strict=True)):
        ax = fig.add_subplot(1, len(steps), n + 1, projection="3d")
        ground = np.array([[centre[0] - half, centre[1] - half], [centre[0] + half, centre[1] + half]])
        gx, gy = np.meshgrid(ground[:, 0], ground[:, 1])
        ax.plot_surface(gx, gy, np.zeros_like(gx), color="0.85", alpha=0.5, zorder=0)
        for i, p in enumerate(parents):
            if p >= 0:
                seg = pts[[p, i]]
                ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="tab:blue", lw=2.2)
        if len(trunk) >= 3:
            ring = pts[trunk + trunk[:1]]
            ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color="tab:orange", lw=2.5)
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], color="k", s=6)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(0.0, 2 * half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=15, azim=-35)
        ax.set_title(f"t = {traj.t[k]:.2f} s", fontsize=9)
        ax.tick_params(labelsize=6, pad=0)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(3))
        for axis, label in ((ax.xaxis, "x [m]"), (ax.yaxis, "y [m]"), (ax.zaxis, "z [m]")):
            axis.set_label_text(label, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
