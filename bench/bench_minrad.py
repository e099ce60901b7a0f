"""Simulations needed for the same accuracy: the seed's bisection vs the adaptive strategy.

Case: the analytic ellipsoid with normalised semi-axes (R*, 1.5, 1.5, ...) (R* = 0.47): near
R* the failing set is two small caps. Both strategies run n_i iterations (same resolution
h = 2^-n_i); a run succeeds when the true R* lies in [radius - h, radius_upper + h]. For
each strategy a ladder of samples-per-radius n_s is run over many seeds; the cheapest n_s
reaching the target success rate is compared (mean counted simulations per run).

    python bench/bench_minrad.py [--quick] [--dims 4] [--target 0.9]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robustness_ros import Dimension, DisturbanceSpace, estimate_min_radius
from robustness_ros.core.systems.analytic import AnalyticEllipsoid

R_STAR = 0.47


def case(d: int) -> tuple[DisturbanceSpace, AnalyticEllipsoid]:
    bounds = [3.0, 0.5, 200.0]
    space = DisturbanceSpace([Dimension(f"x{i}", -bounds[i % 3], bounds[i % 3]) for i in range(d)])
    axes = np.array([R_STAR] + [1.5] * (d - 1)) * np.array([dim.upper for dim in space.dimensions])
    system = AnalyticEllipsoid(space, axes)
    assert abs(system.exact_min_radius() - R_STAR) < 1e-12
    return space, system


def measure(space, system, strategy: str, samples: int, iterations: int, seeds: int) -> tuple[float, float]:
    wins, sims = 0, []
    for seed in range(seeds):
        r = estimate_min_radius(batch=system._inside, space=space, samples=samples, iterations=iterations,
                                seed=seed, strategy=strategy)
        h = r.resolution
        wins += r.radius - h <= R_STAR <= r.radius_upper + h
        sims.append(r.simulations)
    return wins / seeds, float(np.mean(sims))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer seeds and a shorter ladder (~10 s)")
    ap.add_argument("--dims", type=int, nargs="+", default=None, help="dimensions of D (default 2 4 6)")
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--target", type=float, default=0.9, help="success rate to reach")
    args = ap.parse_args()
    seeds = args.seeds or (30 if args.quick else 100)
    dims = args.dims or ([4] if args.quick else [2, 4, 6])
    ladders = {"bisection": [16, 32, 64, 128, 256, 512, 1024] + ([] if args.quick else [2048, 4096]),
               "adaptive": [4, 8, 16, 32] + ([] if args.quick else [64])}
    print(f"anisotropic ellipsoid, R* = {R_STAR}, other semi-axes 1.5, n_i = {args.iterations} "
          f"(h = {2.0 ** -args.iterations:.4g}), {seeds} seeds per cell, target success {args.target:.0%}")
    for d in dims:
        space, system = case(d)
        best = {}
        print(f"\nd = {d}\n{'strategy':<10} {'n_s':>5} {'success':>8} {'sims/run':>9}")
        for strategy, ladder in ladders.items():
            for ns in ladder:
                t = time.perf_counter()
                ok, sims = measure(space, system, strategy, ns, args.iterations, seeds)
                print(f"{strategy:<10} {ns:>5} {ok:>8.0%} {sims:>9.1f}   ({time.perf_counter() - t:.1f} s)", flush=True)
                if strategy == "bisection":
                    last = (ns, ok, sims)
                if ok >= args.target and strategy not in best:
                    best[strategy] = (ns, ok, sims)
        b, a = best.get("bisection"), best.get("adaptive")
        top = last
        if a and b:
            print(f"-> d = {d}: bisection needs {b[2]:.0f} sims/run (n_s = {b[0]}, {b[1]:.0%}), adaptive "
                  f"{a[2]:.0f} (n_s = {a[0]}, {a[1]:.0%}): {b[2] / a[2]:.1f}x fewer")
        elif a:
            print(f"-> d = {d}: bisection never reached {args.target:.0%} (n_s = {top[0]}: {top[1]:.0%} at {top[2]:.0f} "
                  f"sims/run); adaptive {a[2]:.0f} sims/run (n_s = {a[0]}, {a[1]:.0%}): > {top[2] / a[2]:.1f}x fewer")
        else:
            print(f"-> d = {d}: adaptive did not reach {args.target:.0%} on this ladder")


if __name__ == "__main__":
    main()
