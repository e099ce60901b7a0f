"""Which MuJoCo time step and solver settings the Laikago experiments need: brute-force labels
at each candidate against a fine reference (dt 1/4000, implicitfast), on a grid of every
experiment's D (every node simulated as one batch, each setting settling on its own).

Prints per candidate the labels (recovered or not) and failure reasons that differ from the
reference, the recovered count, the wall time of the grid and simulated steps per wall second.

    ./run.sh -- python bench/bench_mujoco_solver.py [--resolution 15] [--experiments laikago_push ...]
"""

from __future__ import annotations

import argparse
import functools
import os
import time

import numpy as np

from robustness_ros.core.analysis.brute_force import grid_axes
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system
from robustness_ros.core.systems.settled import SettleError

print = functools.partial(print, flush=True)  # noqa: A001

EXPERIMENTS = ["laikago_push_mujoco", "laikago_drop_mujoco", "laikago_swing_mujoco"]
IMPLICIT = {"system.settings.mujoco_integrator": "implicitfast"}
REFERENCE = ("dt 1/4000, implicitfast", {"system.dt": 0.00025, **IMPLICIT})
CANDIDATES = [
    ("dt 1/1000, euler", {"system.dt": 0.001}),
    ("dt 1/500, euler (the experiments')", {}),
    ("dt 1/250, euler", {"system.dt": 0.004}),
    ("dt 1/1000, implicitfast", {"system.dt": 0.001, **IMPLICIT}),
    ("dt 1/500, implicitfast", IMPLICIT),
    ("dt 1/250, implicitfast", {"system.dt": 0.004, **IMPLICIT}),
    ("dt 1/500, euler, elliptic friction cone", {"system.settings.mujoco_cone": "elliptic"}),
]


def grid(experiment: str, resolution: int, overrides: dict) -> tuple[np.ndarray, list[str], float, float]:
    """Labels, reasons, wall seconds of the grid and simulated steps per wall second."""
    exp = load_experiment(experiment, overrides)
    system = build_system(exp)
    u0, u1 = grid_axes(exp.space, resolution)
    nodes = exp.space.to_physical(np.array([(a, b) for a in u0 for b in u1]))
    t0 = time.perf_counter()
    results = system.run_batch(nodes)
    wall = time.perf_counter() - t0
    steps = sum(round(r.sim_duration / system.dt) for r in results)
    system.close()
    return np.array([r.recovered for r in results]), [r.reason for r in results], wall, steps / wall


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiments", nargs="*", default=EXPERIMENTS)
    ap.add_argument("--resolution", type=int, default=15)
    args = ap.parse_args(argv)
    n = args.resolution ** 2
    for experiment in args.experiments:
        print(f"\n{experiment} {args.resolution}x{args.resolution} grid ({n} trials); "
              "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
        ref, ref_reasons, ref_wall, ref_rate = grid(experiment, args.resolution, REFERENCE[1])
        print("| setting | labels changed | reasons changed | recovered | wall s | steps/s |")
        print(f"| {REFERENCE[0]} (reference) | - | - | {int(ref.sum())}/{n} | {ref_wall:.1f} | {ref_rate:.0f} |")
        for label, overrides in CANDIDATES:
            try:
                labels, reasons, wall, rate = grid(experiment, args.resolution, overrides)
            except SettleError as exc:
                print(f"| {label} | does not settle: {str(exc)[:80]} |")
                continue
            changed = int((labels != ref).sum())
            reasons_changed = sum(a != b for a, b in zip(reasons, ref_reasons, strict=True))
            print(f"| {label} | {changed} | {reasons_changed} | {int(labels.sum())}/{n} | {wall:.1f} | {rate:.0f} |")


if __name__ == "__main__":
    main()
