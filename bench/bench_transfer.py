"""What sending a task's results back from a worker costs, per trial: as one TrialBatch
(arrays) and as a list of TrialResult records, side by side in one run.

Measured the way the process backend moves them: a forked child pickles the results
(``ForkingPickler``, as ``Connection.send`` does) and writes them to a pipe; the caller
reads, unpickles and records them in a job (``Job.record_results``, what the dispatcher
does). The child's and the caller's sides are timed separately (they run on two cores, but
the caller's side is serial for every worker); the results are the pendulum's, from
``run_batch`` on a grid of its disturbance space. The per-trial numbers are what
``core/evaluation/costs.py`` charges a split (``TRANSFER``, ``TRANSFER_ARRAY``).

    ./run.sh -- python bench/bench_transfer.py [--trials 80000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import time
from multiprocessing import get_context
from multiprocessing.reduction import ForkingPickler

import numpy as np

from robustness_ros.core.evaluation.jobs import Job
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system


class _Key:
    key = "pendulum"


def child(conn, results, repeats: int) -> None:
    for _ in range(repeats):
        conn.recv_bytes()                       # go
        t = time.perf_counter()
        conn.send_bytes(ForkingPickler.dumps(results))
        conn.send(time.perf_counter() - t)


def measure(results, repeats: int) -> tuple[float, float, int]:
    """Best child-side (pickle + write) and caller-side (read + unpickle + record) seconds, and the bytes."""
    parent, kid = get_context("fork").Pipe()
    proc = get_context("fork").Process(target=child, args=(kid, results, repeats))
    proc.start()
    sent, got, size = [], [], 0
    for _ in range(repeats):
        parent.send_bytes(b"go")
        while not parent.poll(0.001):
            pass
        t = time.perf_counter()
        payload = parent.recv_bytes()
        loaded = ForkingPickler.loads(payload)
        job = Job(_Key(), np.zeros((len(loaded), 2)), None, False, False)
        job.record_results(range(len(loaded)), loaded)
        got.append(time.perf_counter() - t)
        sent.append(parent.recv())
        size = len(payload)
    proc.join()
    return min(sent), min(got), size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=80000, help="trials in the task (a 400x400 grid's half)")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    s = build_system(load_experiment("pendulum"))
    side = int(np.sqrt(args.trials))
    u = np.stack(np.meshgrid(np.linspace(-1, 1, side), np.linspace(-1, 1, side), indexing="ij"), -1).reshape(-1, 2)
    batch = s.run_batch(s.space.to_physical(u))
    records = list(batch)                       # the same outcomes as TrialResult records
    n = len(batch)
    print(f"load average {os.getloadavg()[0]:.2f}; pendulum, one task of {n} trials, best of {args.repeats}")
    print(f"{'results as':18s} {'bytes':>10s} {'worker s':>9s} {'caller s':>9s} {'us/trial worker':>16s} "
          f"{'us/trial caller':>16s}")
    for label, results in (("TrialBatch", batch), ("TrialResult list", records)):
        sent, got, size = measure(results, args.repeats)
        print(f"{label:18s} {size:10d} {sent:9.4f} {got:9.4f} {sent / n * 1e6:16.3f} {got / n * 1e6:16.3f}")


if __name__ == "__main__":
    main()
