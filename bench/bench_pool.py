"""Process-pool speed-up: serial vs a 2-process pool on a CPU-bound trial (~20 ms of pure
Python per trial, the analytic system's ``cpu_time``), measured side by side in one run,
plus one whole minRad run both ways (same result required).

``--overhead``: instead, what the caller-or-workers rule of core/evaluation/costs.py is
decided from: the per-task overhead of a warm process pool (round trip of a one-trial task
less the trial's own wall time) and, per experiment, the measured cost of a single trial and
of a minRad sphere (the batch a run sends most), with where the rule sends each.

    python bench/bench_pool.py [--quick] [--workers 2] [--trials 120] [--cpu-ms 20]
    python bench/bench_pool.py --overhead [--repeats 200]
    python bench/bench_pool.py --cancel [--repeats 20]

``--cancel``: how promptly ``should_stop`` ends an evaluation (the test suite only checks
that it does): from the stop, set at a random moment of a batch of 50 ms trials, to the
call's return, serial and process pool side by side.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from robustness_ros.core.evaluation import ExperimentSystemFactory, ProcessPool, SerialPool
from robustness_ros.core.evaluation.costs import LOCAL_FACTOR, Costs
from robustness_ros.core.evaluation.trials import is_batch
from robustness_ros.core.minrad.run import run_experiment_minrad
from robustness_ros.core.minrad.sampling import random_directions
from robustness_ros.core.model.experiment import load_experiment


def timed(pool, factory, points) -> tuple[float, list[bool]]:
    start = time.perf_counter()
    ev = pool.evaluate(factory, points, stop_on_failure=False)
    return time.perf_counter() - start, [r.recovered for r in ev.results]


def overhead(repeats: int) -> None:
    """Per-task overhead of a warm process pool, and each experiment's trial and sphere costs."""
    print("load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    factory = ExperimentSystemFactory.from_experiment(load_experiment("analytic_ball", {"system.settings.batch": False}))
    point = np.array([[10.0, 5.0]])
    with ProcessPool(2) as pool:
        pool.evaluate(factory, np.zeros((4, 2)), stop_on_failure=False)  # warm: workers built the system
        extra = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            ev = pool.evaluate(factory, point)
            extra.append(time.perf_counter() - t0 - ev.results[0].wall_duration)
    over = statistics.median(extra)
    print(f"per-task overhead (one-trial evaluate on a warm 2-process pool, less the trial): median "
          f"{over * 1e3:.3f} ms, p90 {sorted(extra)[int(0.9 * len(extra))] * 1e3:.3f} ms over {repeats}")
    print(f"a split must save more than {LOCAL_FACTOR:g} x overhead = {LOCAL_FACTOR * over * 1e3:.2f} ms "
          "(and 40 % of the job)")
    print("| experiment | single trial ms | sphere (n) ms | fitted a + b n: a ms, b ms | sphere goes to |")
    with SerialPool() as serial:
        for name in ("analytic_ball", "ellipsoid", "mass_spring", "pendulum", "van_der_pol", "forced_pendulum",
                     "cloth", "bullet_pendulum", "laikago_push"):
            exp = load_experiment(name)
            f = ExperimentSystemFactory.from_experiment(exp)
            n = exp.minrad.samples
            sphere = exp.space.to_physical(0.5 * random_directions(n, exp.space.dim, np.random.default_rng(0)))
            serial.evaluate(f, np.zeros((1, exp.space.dim)))  # build
            costs = Costs(over)
            one = serial.evaluate(f, sphere[:1]).results
            costs.observe(f.key, one)
            t0 = time.perf_counter()
            ev = serial.evaluate(f, sphere, stop_on_failure=False)
            whole = time.perf_counter() - t0
            batch = is_batch(serial._serial.runner.system(f.key, f, None))
            if batch:
                costs.observe(f.key, ev.results)
            else:
                for r in ev.results:
                    costs.observe(f.key, [r])
            a, b = costs.batch(f.key)
            where = "caller" if costs.local(f.key, n, 2 if batch else n, False, batch, 2) else "workers"
            print(f"| {name} | {one[0].wall_duration * 1e3:.2f} | {whole * 1e3:.1f} ({n}) | {a * 1e3:.1f}, "
                  f"{b * 1e3:.3f} | {where} |")


def cancel_latency(repeats: int, workers: int) -> None:
    """Seconds from should_stop turning true to evaluate returning, per pool (median, max)."""
    print("load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    exp = load_experiment("analytic_ball", {"system.settings.batch": False, "system.settings.sleep": 0.05})
    factory = ExperimentSystemFactory.from_experiment(exp)
    points = np.zeros((200, 2))
    rng = np.random.default_rng(0)
    with SerialPool() as serial, ProcessPool(workers) as pool:
        rows = {}
        for name, p in (("serial", serial), (f"{workers}-process", pool)):
            p.evaluate(factory, points[:workers], stop_on_failure=False)  # warm up
            lat = []
            for _ in range(repeats):
                at = time.perf_counter() + rng.uniform(0.1, 0.4)
                p.evaluate(factory, points, stop_on_failure=False, should_stop=lambda at=at: time.perf_counter() >= at)
                lat.append(time.perf_counter() - at)
            rows[name] = lat
        print("| pool | cancel latency median ms | max ms | (trial: 50 ms) |")
        for name, lat in rows.items():
            print(f"| {name} | {statistics.median(lat) * 1e3:.1f} | {max(lat) * 1e3:.1f} | |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--overhead", action="store_true", help="the per-task overhead and trial costs (see above)")
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="fewer trials (~10 s)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--trials", type=int, default=None)
    ap.add_argument("--cpu-ms", type=float, default=20.0)
    ap.add_argument("--cancel", action="store_true", help="should_stop latency (see above)")
    args = ap.parse_args()
    if args.cancel:
        cancel_latency(min(args.repeats, 50), args.workers)
        return
    if args.overhead:
        overhead(args.repeats)
        return
    trials = args.trials or (40 if args.quick else 160)
    exp = load_experiment("analytic_ball", {"system.settings.cpu_time": args.cpu_ms / 1000.0,
                                            "system.settings.batch": False})
    factory = ExperimentSystemFactory.from_experiment(exp)
    points = np.random.default_rng(0).uniform(-1, 1, (trials, 2)) * np.array([200.0, 100.0])
    with SerialPool() as serial, ProcessPool(args.workers) as pool:
        timed(pool, factory, points[: 2 * args.workers])  # warm up: workers import and build the system
        timed(serial, factory, points[:2])
        t_serial, r_serial = timed(serial, factory, points)
        t_pool, r_pool = timed(pool, factory, points)
        assert r_serial == r_pool, "the pool changed outcomes"
        print(f"{trials} trials of {args.cpu_ms:.0f} ms CPU each")
        print(f"serial            {t_serial:7.2f} s   {1000 * t_serial / trials:6.1f} ms/trial")
        print(f"{args.workers}-process pool    {t_pool:7.2f} s   {1000 * t_pool / trials:6.1f} ms/trial")
        print(f"speed-up          {t_serial / t_pool:7.2f}x  (goal >= 1.8x on 2 idle cores)")
        kw = {"samples": 8 if args.quick else 16, "iterations": 5 if args.quick else 6, "seed": 0}
        t = time.perf_counter()
        a = run_experiment_minrad(exp, serial, **kw)
        t_a = time.perf_counter() - t
        t = time.perf_counter()
        b = run_experiment_minrad(exp, pool, **kw)
        t_b = time.perf_counter() - t
        same = a.radius == b.radius and a.history == b.history and a.simulations == b.simulations
        print(f"minRad run        serial {t_a:.2f} s, pool {t_b:.2f} s: {t_a / t_b:.2f}x; "
              f"{a.simulations} counted sims, pool ran {b.simulations_total} (wasted "
              f"{b.simulations_total - b.simulations}); identical result: {same}")


if __name__ == "__main__":
    main()
