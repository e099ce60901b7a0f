"""Which recorded steps of a trajectory a log keeps: decimation, the step cap, shape checks.

:func:`logged_steps` picks the steps (:func:`kept_indices`) and checks the trajectory's
arrays before the writer takes its lock, so a malformed trajectory is refused with a
message naming the trial and writes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.system import Trajectory


def kept_indices(t: np.ndarray, decimation: int, max_steps: int, dt: float | None = None) -> np.ndarray:
    """Indices of the recorded steps to log, at most ``max_steps``. Without ``dt``: every
    ``decimation``-th record. With ``dt`` (the system's time step): the first record in each
    interval of ``decimation * dt`` seconds, which leaves a trajectory the system already
    decimated (the pybullet systems record every ``log.decimation``-th step themselves)
    unchanged and decimates a full-rate one (the ODE systems) - never both."""
    if decimation == 1 or len(t) == 0:
        keep = np.arange(len(t))
    elif dt is None:
        keep = np.arange(0, len(t), decimation)
    else:
        bins = np.floor((t - t[0]) / (decimation * dt) + 1e-6).astype(np.int64)
        keep = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
    return keep[:max_steps]


@dataclass
class LoggedSteps:
    """The kept steps of one trajectory, as the encoders take them."""

    rel_ns: np.ndarray             # (T,) int64, simulated time of each step in ns
    names: list[str]
    position: np.ndarray           # (T, n)
    velocity: np.ndarray           # (T, n)
    effort: np.ndarray | None      # (T, n)
    base_pose: np.ndarray | None   # (T, 7)
    links: list[str] | None = None           # TF child frames
    link_parents: list[str] | None = None    # their parent frames
    link_transforms: np.ndarray | None = None  # (T, L, 7)


def logged_steps(traj: Trajectory, trial_id: int, decimation: int, max_steps: int,
                 dt: float | None = None) -> LoggedSteps:
    """The steps of ``traj`` to log; raises ``ValueError`` naming the trial when its arrays
    do not fit its times and names."""
    t = np.asarray(traj.t, dtype=float)
    keep = kept_indices(t, decimation, max_steps, dt)
    n = len(traj.names)

    def rows(values, width: int) -> np.ndarray | None:
        return None if values is None else np.asarray(values, dtype=float).reshape(len(t), width)[keep]

    links = getattr(traj, "links", None)
    n_links = len(links) if links is not None else 0
    try:
        position, velocity = rows(traj.position, n), rows(traj.velocity, n)
        effort, base_pose = rows(traj.effort, n), rows(traj.base_pose, 7)
        transforms = rows(getattr(traj, "link_transforms", None) if n_links else None, n_links * 7)
        if n_links and len(traj.link_parents) != n_links:
            raise ValueError
    except ValueError:
        fields = ("position", "velocity", "effort", "base_pose", "link_transforms")
        shapes = {k: np.shape(getattr(traj, k, None)) for k in fields}
        raise ValueError(f"trial {trial_id}: trajectory of {len(t)} steps and {n} names has inconsistent "
                         f"shapes {shapes}") from None
    return LoggedSteps(np.round(t[keep] * 1e9).astype(np.int64), list(traj.names), position, velocity, effort,
                       base_pose, list(links) if n_links else None, list(traj.link_parents) if n_links else None,
                       None if transforms is None else transforms.reshape(len(keep), n_links, 7))
