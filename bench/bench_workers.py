"""1 vs 2 workers, end to end, side by side in one run: every experiment's minRad at its
defaults, and brute-force grids, each timed from the pool's creation (worker start-up
included, as a CLI run pays it) to the answer, the two worker counts interleaved over the
repeats so load hits both alike, each run started once ``--idle`` cores of the machine are free
(other people's jobs share it; the table says how many were). The answers must be identical.

Goal (docs/scaling.md): 2 workers never slower than 1 on any experiment or grid; >= 1.7x on
laikago_push minRad and on the 160,000-trial (400 x 400) compiled pendulum grid, whose
results come back from the workers as arrays (``TrialBatch``).

    ./run.sh -- python bench/bench_workers.py [--repeats N] [--only NAME ...] [--grids-only] [--no-grids]
                                                [--idle 1.8] [--patience 120]
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import time

from robustness_ros.core.analysis.brute_force import grid_map
from robustness_ros.core.evaluation import ExperimentSystemFactory, make_pool
from robustness_ros.core.minrad.run import run_experiment_minrad
from robustness_ros.core.model.experiment import available_experiments, load_experiment
from robustness_ros.core.model.trial_batch import total_wall

print = functools.partial(print, flush=True)  # noqa: A001  (progress visible through pipes)

# (experiment, resolution): 22,500, 160,000 and 225 trials
GRIDS = [("pendulum", 150), ("pendulum", 400), ("laikago_push", 15)]


def load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def idle_cores(seconds: float = 0.5) -> float:
    """Cores idle over the next ``seconds`` (from /proc/stat; time of niced processes counts as
    idle: they yield to a benchmark at the default priority)."""
    def sample():
        with open("/proc/stat") as fh:
            fields = [float(v) for v in fh.readline().split()[1:]]
        return fields[1] + fields[3] + fields[4], sum(fields)
    idle0, total0 = sample()
    time.sleep(seconds)
    idle1, total1 = sample()
    return os.cpu_count() * (idle1 - idle0) / max(1e-9, total1 - total0)


def wait_for_idle(cores: float, patience: float) -> float:
    """Wait (at most ``patience`` s) until ``cores`` cores are idle; the idle cores last seen."""
    deadline = time.monotonic() + patience
    while True:
        idle = idle_cores()
        if idle >= cores or time.monotonic() > deadline:
            return idle


def minrad_once(name: str, workers: int) -> tuple[float, float, tuple]:
    """Wall time of one minRad run at the experiment's defaults, pool start-up included, and
    the summed wall time of its counted trials."""
    experiment = load_experiment(name)
    walls = []
    t0 = time.perf_counter()
    with make_pool(workers) as pool:
        r = run_experiment_minrad(experiment, pool, on_trial=lambda rec: walls.append(rec.result.wall_duration))
        wall = time.perf_counter() - t0
    return wall, sum(walls), (r.radius, r.radius_upper, r.simulations, [h.radius for h in r.history])


def grid_once(name: str, resolution: int, workers: int) -> tuple[float, float, tuple]:
    """Wall time of one brute-force grid (no stop on failure), pool start-up included, and the
    summed wall time of its trials."""
    experiment = load_experiment(name)
    factory = ExperimentSystemFactory.from_experiment(experiment)
    params = experiment.parameters.defaults()
    walls = []
    t0 = time.perf_counter()
    with make_pool(workers) as pool:
        def evaluate(points, **options):
            ev = pool.evaluate(factory, points, parameters=params, **options)
            walls.append(total_wall(ev.results))
            return ev

        grid = grid_map(evaluate, experiment.space, resolution, on_progress=lambda k: None)  # as the CLI does
        wall = time.perf_counter() - t0
    return wall, sum(walls), (grid.recovered.tolist(),)


def side_by_side(label: str, run, repeats: int, idle: float, patience: float) -> tuple[float, float]:
    """Median wall times of ``run(1)`` and ``run(2)``, interleaved (1, 2, 2, 1, ...), each
    started once ``idle`` cores are idle (or after ``patience`` s)."""
    times: dict[int, list[float]] = {1: [], 2: []}
    busy: dict[int, list[float]] = {1: [], 2: []}
    answers: dict[int, tuple] = {}
    seen = []
    for rep in range(repeats):
        for workers in ((1, 2) if rep % 2 == 0 else (2, 1)):
            seen.append(wait_for_idle(idle, patience))
            wall, trials, answer = run(workers)
            times[workers].append(wall)
            busy[workers].append(trials)
            if workers in answers and answers[workers] != answer:
                raise AssertionError(f"{label}: {workers} worker(s) gave a different answer on a repeat")
            answers[workers] = answer
    if answers[1] != answers[2]:
        raise AssertionError(f"{label}: 1 and 2 workers gave different answers")
    t1, t2 = statistics.median(times[1]), statistics.median(times[2])
    # the same trials took this much longer side by side: another process on the second core,
    # or shared caches; it bounds the speed-up at 2 / slower
    slower = statistics.median(busy[2]) / max(1e-9, statistics.median(busy[1]))
    spread = " ".join(f"{t:.3g}" for t in times[1]) + " | " + " ".join(f"{t:.3g}" for t in times[2])
    print(f"| {label:<26} | {t1:8.3g} | {t2:8.3g} | {t1 / t2:5.2f}x | {slower:4.2f}x | {load()} | "
          f"{min(seen):.1f}-{max(seen):.1f} | {spread}")
    return t1, t2


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", nargs="*", help="these experiments only")
    ap.add_argument("--grids-only", action="store_true")
    ap.add_argument("--no-grids", action="store_true")
    ap.add_argument("--idle", type=float, default=1.8, help="cores that must be idle before each run")
    ap.add_argument("--patience", type=float, default=120.0, help="s to wait for them at most")
    args = ap.parse_args(argv)
    names = args.only or sorted(available_experiments())
    print(f"{load()}; {args.repeats} interleaved repeats, medians; wall s from pool creation to the answer")
    print("| run                        | 1 worker | 2 workers| ratio | trials slower | load (1, 5, 15 min) "
          "| idle cores at starts | every repeat (1 | 2)")
    print("|----------------------------|----------|----------|-------|------|---------------------|------|------|")
    if not args.grids_only:
        for name in names:
            side_by_side(f"minrad {name}", functools.partial(minrad_once, name), args.repeats, args.idle,
                         args.patience)
    if not args.no_grids:
        for name, resolution in GRIDS:
            if args.only and name not in args.only:
                continue
            side_by_side(f"grid {name} {resolution}x{resolution}", functools.partial(grid_once, name, resolution),
                         args.repeats, args.idle, args.patience)


if __name__ == "__main__":
    main()
