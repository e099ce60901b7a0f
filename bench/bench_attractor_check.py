"""What the attractor check costs, measured side by side in one run: per experiment, the
earlier check (the probes as ordinary trials that must recover) vs the contraction check
(the probes run for ``attractor.stability_horizon`` with no recovery rule), each after a
warm-up that built and settled the system, in the same pool; simulated seconds (every
phase of a cycle counted), wall time, and the wall time of one whole minRad run at the
experiment's defaults for scale.

    ./run.sh -- python bench/bench_attractor_check.py [--experiments cloth,laikago_push] [--workers 2]
"""

from __future__ import annotations

import argparse
import functools
import time

from robustness_ros.core.evaluation import make_pool
from robustness_ros.core.minrad.attractor_check import check_experiment
from robustness_ros.core.minrad.run import MinRadRun
from robustness_ros.core.model.experiment import load_experiment

print = functools.partial(print, flush=True)  # noqa: A001  (progress visible through pipes)


def simulated(check, phases: int) -> float:
    """Simulated seconds of a check: the origin once per phase, each probe at every phase."""
    return phases * sum(r.sim_duration for r in [check.origin, *check.probes])


def measure(name: str, workers: int, minrad: bool) -> None:
    experiment = load_experiment(name)
    run = MinRadRun.from_request(experiment, log_mode="off")
    phases = len(experiment.attractor.phases)
    with make_pool(workers) as pool:
        run.attractor_check(pool)                      # warm-up: every worker builds and settles the system
        start = time.perf_counter()
        evaluate = functools.partial(pool.evaluate, run.factory, parameters=run.parameters)
        old = check_experiment(experiment, evaluate, run.settings.seed)
        old_wall = time.perf_counter() - start
        start = time.perf_counter()
        new = run.attractor_check(pool)
        new_wall = time.perf_counter() - start
        print(f"{name:14s} horizon {experiment.attractor.stability_horizon:g} s, {len(new.probes)} probes x "
              f"{phases} phase(s), {workers} worker(s)")
        print(f"  recovery check     {simulated(old, phases):8.1f} sim s  {old_wall:7.2f} s wall  stable={old.stable}")
        print(f"  contraction check  {simulated(new, phases):8.1f} sim s  {new_wall:7.2f} s wall  stable={new.stable}"
              f"  ({new_wall / max(old_wall, 1e-9):.1f}x the wall time)")
        if minrad:
            start = time.perf_counter()
            result = run.execute(pool)
            print(f"  a whole minRad run {result.simulations:5d} simulations  {time.perf_counter() - start:7.2f} s wall "
                  f"(R* in [{result.radius:.3g}, {result.radius_upper:.3g}])")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--experiments", default="cloth,laikago_push")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-minrad", action="store_true", help="skip the whole minRad run")
    args = parser.parse_args()
    for name in args.experiments.split(","):
        measure(name, args.workers, not args.no_minrad)


if __name__ == "__main__":
    main()
