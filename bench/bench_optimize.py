"""How many robustness evaluations grid search and CMA-ES need for the same answer.

Ellipsoid (1-D P, known optimum shape = 2/3, R* = 2/3): the grid needs resolution r with
spacing 1.6 / (r - 1) <= tol to guarantee a node within ``tol`` of the optimum; CMA-ES is
run for several seeds and we report the evaluations after which its best candidate stays
within ``tol`` (and its R* within ``tol`` of 2/3). Pendulum (2-D P, no closed form): the
grid's best radius at r x r against CMA-ES's best after the same number of evaluations.
Everything runs through one serial pool (ODE batch systems); numbers side by side.

    ./run.sh -- python bench/bench_optimize.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time

from robustness_ros.core.evaluation import SerialPool
from robustness_ros.core.optimize.run import optimize_experiment

OPTIMUM = 2 / 3


def true_radius(shape: float) -> float:
    return min(shape, (2 - shape) / 2)


def first_within(result, tol: float) -> int | None:
    """Evaluations after which the best-so-far design is within tol of the optimum for good."""
    best, hit = None, None
    for c in result.candidates:
        if best is None or c.radius > best.radius:
            best = c
        ok = abs(best.parameters["shape"] - OPTIMUM) <= tol
        hit = (hit if hit is not None else c.index + 1) if ok else None
    return hit


def run(pool, experiment, **fields):
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        result = optimize_experiment(experiment, pool, out=out, log_mode="off", report=False, **fields)
    return result, time.perf_counter() - t0


def ellipsoid(pool, tol: float, seeds: int, samples: int, iterations: int) -> None:
    print(f"\nellipsoid, 1-D P: evaluations until the best design is within {tol} of shape = 2/3 "
          f"(n_s = {samples}, n_i = {iterations})")
    r = math.ceil(1.6 / tol) + 1
    grid, t = run(pool, "ellipsoid", method="grid", resolution=r, budget=r, samples=samples, iterations=iterations)
    g_err = abs(grid.best_parameters["shape"] - OPTIMUM)
    print(f"{'method':<8} {'evaluations':>11} {'|shape - 2/3|':>14} {'best R*':>8} {'true R*':>8} "
          f"{'sims':>7} {'time s':>7}")
    print(f"{'grid':<8} {r:>11} {g_err:>14.4f} {grid.best_radius:>8.4f} "
          f"{true_radius(grid.best_parameters['shape']):>8.4f} {grid.simulations:>7} {t:>7.1f}")
    needed = []
    for seed in range(seeds):
        res, t = run(pool, "ellipsoid", method="cmaes", budget=60, samples=samples, iterations=iterations, seed=seed)
        n = first_within(res, tol)
        needed.append(n if n is not None else float("inf"))
        shape = res.best_parameters["shape"]
        print(f"{'cmaes/' + str(seed):<8} {str(n) if n else '>60':>11} {abs(shape - OPTIMUM):>14.4f} "
              f"{res.best_radius:>8.4f} {true_radius(shape):>8.4f} {res.simulations:>7} {t:>7.1f}")
    finite = [n for n in needed if n != float("inf")]
    print(f"cmaes median evaluations to within {tol}: "
          f"{statistics.median(finite) if finite else 'n/a'} ({len(finite)}/{seeds} runs reached it in 60); "
          f"grid: {r}")


def pendulum(pool, r: int, samples: int, iterations: int, seeds: int) -> None:
    n = r * r
    print(f"\npendulum, 2-D P (damping x length): best R* after {n} evaluations "
          f"(n_s = {samples}, n_i = {iterations}, popsize 6)")
    grid, t = run(pool, "pendulum", method="grid", resolution=r, budget=n, samples=samples, iterations=iterations)
    print(f"{'method':<8} {'evaluations':>11} {'best R*':>8} {'upper':>8} {'damping':>8} {'length':>7} {'time s':>7}")
    b = grid.best_parameters
    print(f"{'grid':<8} {n:>11} {grid.best_radius:>8.4f} {grid.best_radius_upper:>8.4f} {b['damping']:>8.3f} "
          f"{b['length']:>7.3f} {t:>7.1f}")
    for seed in range(seeds):
        budget = (n // 6) * 6
        res, t = run(pool, "pendulum", method="cmaes", budget=budget, samples=samples, iterations=iterations,
                     seed=seed)
        b = res.best_parameters
        print(f"{'cmaes/' + str(seed):<8} {res.evaluations:>11} {res.best_radius:>8.4f} {res.best_radius_upper:>8.4f} "
              f"{b['damping']:>8.3f} {b['length']:>7.3f} {t:>7.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer seeds, coarser settings (about a minute)")
    args = ap.parse_args()
    with SerialPool() as pool:
        if args.quick:
            ellipsoid(pool, tol=0.05, seeds=3, samples=12, iterations=7)
            pendulum(pool, r=3, samples=6, iterations=4, seeds=1)
        else:
            ellipsoid(pool, tol=0.02, seeds=6, samples=16, iterations=8)
            pendulum(pool, r=5, samples=8, iterations=5, seeds=3)


if __name__ == "__main__":
    main()
