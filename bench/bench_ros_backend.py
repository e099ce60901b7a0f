"""The ros backend's cost against the process backend, side by side in one run.

1. Per-trial overhead on a cheap system (analytic_ball, one trial per task): a one-trial
   evaluate on a warm pool, less the trial's own wall time, for the process backend (one
   worker process, a pipe) and the ros backend (one spawned simulator_node, an ``evaluate``
   request over DDS loopback). Goal: < 5 ms per trial over DDS.
2. A whole minRad run of laikago_push end to end (spawn and settling excluded: both pools
   are warmed first; the fastest of ``--laikago-repeats`` runs), process backend vs ros backend with the same number of workers; the
   two must give the same radii. Goal: the ros run within 10 % of the process run.

    python bench/bench_ros_backend.py [--repeats 200] [--workers 2] [--samples 4 --iterations 3]
        [--laikago-repeats 3] [--no-laikago]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import rclpy

from robustness_ros.core.evaluation import ExperimentSystemFactory, ProcessPool
from robustness_ros.core.minrad.run import MinRadRun
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.nodes.ros_backend import RosPool
from robustness_ros.nodes.simulators import SpawnedSimulators

CHEAP = "analytic_ball"


def per_trial(pool, factory, repeats: int, params) -> tuple[float, float]:
    """Median and p90 (s) of one-trial evaluate round trips less the trial's wall time."""
    point = np.array([[10.0, 5.0]])
    pool.evaluate(factory, np.zeros((8, 2)), parameters=params, stop_on_failure=False)  # warm: built, connected
    extra = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ev = pool.evaluate(factory, point, parameters=params)
        extra.append(time.perf_counter() - t0 - ev.results[0].wall_duration)
    extra.sort()
    return statistics.median(extra), extra[int(0.9 * len(extra))]


def ros_pool(experiment, workers: int, parameters) -> RosPool:
    return RosPool(SpawnedSimulators(os.path.abspath(experiment.source), workers, parameters),
                   experiment.space.names, parameters=parameters)


def overhead(repeats: int) -> None:
    exp = load_experiment(CHEAP)
    factory = ExperimentSystemFactory.from_experiment(exp)
    params = exp.parameters.defaults()
    with ProcessPool(1) as pool:
        proc = per_trial(pool, factory, repeats, params)
    with ros_pool(exp, 1, params) as pool:
        ros = per_trial(pool, factory, repeats, params)
    print(f"| per-trial overhead ({CHEAP}, {repeats} one-trial evaluates) | median ms | p90 ms |")
    print("|---|---|---|")
    print(f"| process backend (1 worker, pipe) | {proc[0] * 1e3:.3f} | {proc[1] * 1e3:.3f} |")
    print(f"| ros backend (1 simulator_node, DDS loopback) | {ros[0] * 1e3:.3f} | {ros[1] * 1e3:.3f} |")
    print(f"ros - process: {(ros[0] - proc[0]) * 1e3:.3f} ms per trial (goal < 5 ms)")


def laikago(workers: int, samples: int, iterations: int, repeats: int) -> None:
    request = dict(samples=samples, iterations=iterations, seed=3, log_mode="off")
    run = MinRadRun.from_request("laikago_push", **request)
    exp = run.experiment
    factory = ExperimentSystemFactory.from_experiment(exp)
    times, results, started, trial = {}, {}, {}, {}
    for name, make in (("process", lambda: ProcessPool(workers)),
                       ("ros", lambda: ros_pool(exp, workers, run.parameters))):
        with make() as pool:
            t0 = time.perf_counter()
            pool.evaluate(factory, np.zeros((4 * workers, exp.space.dim)), parameters=run.parameters,
                          stop_on_failure=False)  # warm: every worker built and settled
            started[name] = time.perf_counter() - t0
            pushes = np.array([[20.0 * i, 0.0] for i in range(8)])  # recovering pushes, all simulated
            t0 = time.perf_counter()
            ev = pool.evaluate(factory, pushes, parameters=run.parameters, stop_on_failure=False)
            trial[name] = ((time.perf_counter() - t0) / len(pushes), statistics.mean(r.wall_duration for r in ev.results))
            spent = []
            for _ in range(repeats):  # the fastest of repeats: the machine is shared
                t0 = time.perf_counter()
                results[name] = MinRadRun.from_request("laikago_push", **request).execute(pool)
                spent.append(time.perf_counter() - t0)
            times[name] = min(spent)
    same = all((results[n].radius, results[n].radius_upper) == (results["process"].radius,
                                                                results["process"].radius_upper) for n in results)
    print(f"| laikago_push minRad ({samples} samples x {iterations} iterations, {workers} workers, "
          f"{results['process'].simulations} simulations, fastest of {repeats}) | s |")
    print("|---|---|")
    for name in times:
        print(f"| {name} backend | {times[name]:.2f} |")
    print(f"ros / process: {times['ros'] / times['process']:.3f} (goal <= 1.10); same radii: {same}")
    print("laikago_push, 8 pushes in one evaluate (wall per trial / simulation in the worker): "
          + ", ".join(f"{n} {t * 1e3:.1f} / {w * 1e3:.1f} ms" for n, (t, w) in trial.items()))
    print("start-up to the first answers (pool made, workers started, system built and settled): "
          + ", ".join(f"{n} {t:.2f} s" for n, t in started.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--laikago-repeats", type=int, default=3)
    parser.add_argument("--no-laikago", action="store_true")
    args = parser.parse_args()
    print("load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    rclpy.init()
    try:
        overhead(args.repeats)
        if not args.no_laikago:
            laikago(args.workers, args.samples, args.iterations, args.laikago_repeats)
    finally:
        rclpy.shutdown()


if __name__ == "__main__":
    main()
