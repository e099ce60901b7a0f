"""Cheaper pybullet solver settings for Laikago: does an outcome change?

Runs a brute-force grid of ``laikago_push`` (every node simulated, no stop on failure) at
pybullet's defaults (50 solver iterations, one sub-step) at the experiment's ``system.dt`` (1/500
for the torque-PD Laikago) and at each
candidate (fewer solver iterations, a coarser ``system.dt``), in one process, and prints per
candidate the labels that differ from the reference, its reasons' changes and its wall time
and simulated steps per wall second.

    ./run.sh -- python bench/bench_bullet_solver.py [--resolution 15] [--experiment laikago_push]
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

print = functools.partial(print, flush=True)  # noqa: A001

REFERENCE = {"system.settings.solver_iterations": 50}
CANDIDATES = [
    ("solver_iterations 30", {"system.settings.solver_iterations": 30}),
    ("solver_iterations 20", {"system.settings.solver_iterations": 20}),
    ("solver_iterations 10", {"system.settings.solver_iterations": 10}),
    ("dt 1/400", {"system.dt": 1 / 400}),
    ("dt 1/300", {"system.dt": 1 / 300}),
    ("solver_iterations 20, dt 1/400", {"system.settings.solver_iterations": 20, "system.dt": 1 / 400}),
]


def grid(experiment: str, resolution: int, overrides: dict) -> tuple[np.ndarray, list[str], float, float]:
    """Labels, reasons, wall seconds of the trials and simulated steps per wall second."""
    exp = load_experiment(experiment, overrides)
    system = build_system(exp)
    u0, u1 = grid_axes(exp.space, resolution)
    nodes = exp.space.to_physical(np.array([(a, b) for a in u0 for b in u1]))
    t0 = time.perf_counter()
    results = [system.run_trial(p) for p in nodes]
    wall = time.perf_counter() - t0
    steps = sum(round(r.sim_duration / system.dt) for r in results)
    system.close()
    return np.array([r.recovered for r in results]), [r.reason for r in results], wall, steps / wall


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="laikago_push")
    ap.add_argument("--resolution", type=int, default=15)
    ap.add_argument("--only", nargs="*", help="candidate labels to run (default: all)")
    args = ap.parse_args(argv)
    n = args.resolution ** 2
    print(f"{args.experiment} {args.resolution}x{args.resolution} grid ({n} trials); "
          "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    ref, ref_reasons, ref_wall, ref_rate = grid(args.experiment, args.resolution, REFERENCE)
    print("| setting | labels changed | reasons changed | recovered | wall s | steps/s | load |")
    print(f"| pybullet's (50 iterations, 1 sub-step), the experiment's dt | - | - | {int(ref.sum())}/{n} | {ref_wall:.1f} | "
          f"{ref_rate:.0f} | {os.getloadavg()[0]:.2f} |")
    for label, overrides in CANDIDATES:
        if args.only and label not in args.only:
            continue
        labels, reasons, wall, rate = grid(args.experiment, args.resolution, {**REFERENCE, **overrides})
        changed = int((labels != ref).sum())
        reasons_changed = sum(a != b for a, b in zip(reasons, ref_reasons, strict=True))
        print(f"| {label} | {changed} | {reasons_changed} | {int(labels.sum())}/{n} | {wall:.1f} | {rate:.0f} | "
              f"{os.getloadavg()[0]:.2f} |")


if __name__ == "__main__":
    main()
