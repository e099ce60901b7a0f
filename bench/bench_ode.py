"""Vectorised batch vs one-at-a-time integration of the same ODE trials (goal: >= 50x).

For each ODE experiment, the same n disturbances (uniform in normalised D, seeded) are run
once as one ``run_batch`` and once trial by trial with ``run_trial``; outcomes must agree.
Prints wall times and the speed-up side by side.

    ./run.sh -- python bench/bench_ode.py            # 256 trials per system (about 4 minutes)
    ./run.sh -- python bench/bench_ode.py --quick    # 256 trials, two systems (under a minute)

The speed-up grows with the batch size: a batch runs until its slowest trial is decided, so
it is about n x (mean trial length / longest trial length) for small n.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

GOAL = 50.0


def bench(name: str, n: int, seed: int) -> tuple[float, float, int, float]:
    system = build_system(load_experiment(name))
    u = np.random.default_rng(seed).uniform(-1, 1, (n, system.space.dim))
    d = system.space.to_physical(u)
    t = time.perf_counter()
    batch = system.run_batch(d)
    t_batch = time.perf_counter() - t
    t = time.perf_counter()
    single = [system.run_trial(x) for x in d]
    t_single = time.perf_counter() - t
    same = [(a.recovered, a.reason, a.sim_duration) for a in batch] == \
           [(b.recovered, b.reason, b.sim_duration) for b in single]
    if not same:
        raise SystemExit(f"{name}: batch and one-at-a-time outcomes differ")
    sim = sum(r.sim_duration for r in batch)
    return t_batch, t_single, sum(r.recovered for r in batch), sim


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="two systems only (pendulum, ellipsoid)")
    ap.add_argument("--trials", type=int, default=None, help="trials per system (default 256, quick 256)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--systems", nargs="*", default=None)
    args = ap.parse_args()
    n = args.trials or 256
    names = args.systems or (["pendulum", "ellipsoid"] if args.quick else
                             ["pendulum", "forced_pendulum", "mass_spring", "van_der_pol", "ellipsoid", "cloth"])
    print(f"{n} trials per system, seed {args.seed}; same disturbances both ways, outcomes checked equal")
    print(f"{'system':16s} {'recovered':>9s} {'sim s':>9s} {'batch s':>9s} {'one-by-one s':>13s} {'speed-up':>9s}")
    ratios = []
    for name in names:
        t_batch, t_single, recovered, sim = bench(name, n, args.seed)
        ratio = t_single / t_batch
        ratios.append(ratio)
        print(f"{name:16s} {recovered:9d} {sim:9.0f} {t_batch:9.3f} {t_single:13.3f} {ratio:8.1f}x", flush=True)
    worst = min(ratios)
    print(f"worst speed-up {worst:.1f}x (goal >= {GOAL:.0f}x): {'met' if worst >= GOAL else 'NOT met'}")


if __name__ == "__main__":
    main()
