"""Synthetic runs with known values for the log tests (no simulator needed)."""

from __future__ import annotations

import numpy as np

from robustness_ros.core.logs.run_info import make_run_info
from robustness_ros.core.logs.writer import RunLog
from robustness_ros.core.model.records import IterationRecord, TrialRecord
from robustness_ros.core.model.system import Trajectory, TrialResult

JOINTS = [f"{leg}_{part}_joint" for leg in ("FR", "FL", "RR", "RL") for part in ("hip", "upper", "lower")]
DIMS = ["push_x", "push_y"]
DT = 1 / 240


def trajectory(steps: int, trial: int, *, base: bool = True, effort: bool = True, t0: float = 0.0,
               names=JOINTS) -> Trajectory:
    """Values that encode trial, step and joint, so any mix-up shows."""
    t = t0 + np.arange(steps) * DT
    k = np.arange(steps)[:, None]
    j = np.arange(len(names))[None, :]
    position = trial + 0.001 * k + 0.01 * j + np.sin(0.1 * k + j)
    velocity = -position * 0.5 + 1e-7 * k
    pose = None
    if base:
        pose = np.column_stack([0.01 * k[:, 0], np.full(steps, trial), 0.45 - 1e-4 * k[:, 0],
                                np.zeros(steps), np.zeros(steps), np.sin(0.01 * k[:, 0]), np.cos(0.01 * k[:, 0])])
    links = parents = transforms = None
    if base:  # a floating base link and one child link whose transform encodes trial and step
        links, parents = ["base", "leg"], ["world", "base"]
        leg = np.column_stack([np.full(steps, 0.1), np.full(steps, float(trial)), -0.2 - 1e-4 * k[:, 0],
                               np.sin(0.02 * k[:, 0]), np.zeros(steps), np.zeros(steps), np.cos(0.02 * k[:, 0])])
        transforms = np.stack([pose, leg], axis=1)
    return Trajectory(t=t, names=list(names), position=position, velocity=velocity, base_pose=pose,
                      effort=(position * 2.0 if effort else None), links=links, link_parents=parents,
                      link_transforms=transforms)


def make_trials(n: int = 12, steps: int = 50, *, vary: bool = True) -> list[TrialRecord]:
    trials = []
    for i in range(n):
        recovered = i % 3 != 1
        u = np.array([np.cos(i), np.sin(i)]) * 0.5
        traj = trajectory(steps + (i % 4 if vary else 0), i, base=not (vary and i % 5 == 4),
                          effort=not (vary and i % 2 == 1))
        result = TrialResult(recovered=recovered, reason="" if recovered else ("base_height" if i % 2 else "timeout"),
                             sim_duration=float(traj.t[-1]), wall_duration=0.01 * i, trajectory=traj)
        trials.append(TrialRecord(i, i // 4, 0.5 + 0.01 * i, u, u * np.array([100.0, 80.0]), result))
    return trials


def run_info(**extra) -> dict:
    return make_run_info("synthetic_push", parameters={"kp": 40.0, "damping": 0.25}, seed=7,
                         command="robustness minrad synthetic_push --seed 7", experiment_yaml="name: synthetic_push\n",
                         disturbance_names=DIMS, **extra)


URDF = '<?xml version="1.0"?>\n<robot name="synthetic"><link name="base"/><link name="leg"/></robot>\n'


def write_run(path, trials, mode="all", decimation=1, max_steps=100000, iterations=2, **kwargs) -> RunLog:
    kwargs.setdefault("robot_description", URDF)
    with RunLog(path, run_info(), mode=mode, decimation=decimation, max_steps=max_steps, **kwargs) as log:
        for tr in trials:
            log.trial(tr)
        for it in range(iterations):
            log.iteration(iteration(it))
    return log


def iteration(it: int) -> IterationRecord:
    """Iteration ``it`` of a bisection from 1.0 that fails on odd iterations."""
    return IterationRecord(iteration=it, radius=1.0 / 2 ** it, all_recovered=it % 2 == 0, samples_done=4,
                           samples_total=4, failures=it % 2, radius_lower=0.0 if it == 0 else 0.5,
                           radius_upper=1.0 / 2 ** it, simulations=4 * (it + 1))


def kept_steps(length: int, decimation: int, max_steps: int) -> np.ndarray:
    return np.arange(0, length, decimation)[:max_steps]
