"""Log size per experiment: a default goal (the experiment's minrad settings) logged with mode all.

For each experiment (and decimation, ``NAME:N`` to override ``log.decimation``) it runs the
default minRad on a 2-worker process pool and prints the log's size, the simulated seconds
its trials cover, the logged steps per simulated second, and kB per simulated second: what
docs/logging.md's table of ``log.decimation`` choices is measured with.

    python bench/bench_log_size.py pendulum bullet_pendulum laikago_push laikago_push:4
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

DEFAULT = ["pendulum", "forced_pendulum", "van_der_pol", "van_der_pol_workspace", "mass_spring", "cloth",
           "bullet_pendulum", "laikago_push", "laikago_drop", "laikago_swing"]


def measure(spec: str, directory: str, workers: int) -> dict:
    from robustness_ros.core.evaluation import ProcessPool
    from robustness_ros.core.logs.reader import open_log
    from robustness_ros.core.minrad.run import MinRadRun
    from robustness_ros.core.model.experiment import load_experiment

    name, _, decimation = spec.partition(":")
    experiment = load_experiment(name, {"log.decimation": int(decimation)} if decimation else None)
    run = MinRadRun.from_request(experiment, log_mode="all", log_directory=directory)
    start = time.monotonic()
    with ProcessPool(workers) as pool:
        run.execute(pool)
    wall = time.monotonic() - start
    size = os.path.getsize(run.log_path)
    with open_log(run.log_path) as log:
        simulated = sum(t.sim_duration for t in log.trials)
        steps = sum(log.trajectory_steps().values())
        trials = len(log.trials)
    return {"experiment": name, "dt": experiment.system.dt, "decimation": experiment.log.decimation,
            "hz": 1.0 / (experiment.system.dt * experiment.log.decimation), "trials": trials, "simulated": simulated,
            "steps": steps, "mb": size / 1e6, "kb_per_s": size / 1e3 / simulated if simulated else float("nan"),  # (analytic: none simulated)
            "wall": wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("experiments", nargs="*", default=DEFAULT, metavar="NAME[:DECIMATION]")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(f"{'experiment':<22} {'dt':>9} {'dec':>4} {'Hz':>6} {'trials':>6} {'sim s':>8} {'MB':>7} "
          f"{'kB/sim s':>9} {'wall s':>7}")
    with tempfile.TemporaryDirectory() as directory:
        for spec in args.experiments:
            r = measure(spec, directory, args.workers)
            print(f"{r['experiment']:<22} {r['dt']:>9g} {r['decimation']:>4} {r['hz']:>6.1f} {r['trials']:>6} "
                  f"{r['simulated']:>8.0f} {r['mb']:>7.2f} {r['kb_per_s']:>9.2f} {r['wall']:>7.1f}", flush=True)


if __name__ == "__main__":
    main()
