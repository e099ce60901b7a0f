"""The MuJoCo engine against pybullet and against a bare MuJoCo loop, side by side in one run:

1. the main job end to end: ``robustness minrad laikago_push[_mujoco] --workers 1`` (its
   defaults, every trial logged), wall time and trials run per second on each engine
   (goal: MuJoCo >= 5x);
2. per trial: the same grid of laikago_push trials, one at a time, on each engine (goal:
   MuJoCo >= 10x), and on MuJoCo as one batch (``run_batch``);
3. the MuJoCo trial loop (chunked rollout, compiled decisions, one trial at a time) against a
   bare MuJoCo loop (Python calling ``mj_step`` with the push, nothing decided) over the same
   trials for the same number of steps (goal >= 0.8x).

    ./run.sh -- python bench/bench_mujoco.py [--quick] [--grid N] [--repeats N]
"""

from __future__ import annotations

import argparse
import functools
import os
import re
import subprocess
import sys
import tempfile
import time

import mujoco
import numpy as np

from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

print = functools.partial(print, flush=True)  # noqa: A001  (progress visible through pipes)


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def grid(system, n: int) -> np.ndarray:
    u = np.linspace(-1.0, 1.0, n)
    return system.space.to_physical(np.array([(a, b) for a in u for b in u]))


def minrad_cli(experiment: str, extra: list[str]) -> tuple[float, int, str]:
    """Wall time, trials run and the result line of one CLI minRad run (1 worker, logged)."""
    with tempfile.TemporaryDirectory() as logs:
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", experiment, "--workers", "1",
                              "--log-dir", logs, *extra], capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
    run = int(re.search(r"simulations\s+\d+ counted, (\d+) run", out.stdout)[1])
    upper = next(line for line in out.stdout.splitlines() if line.startswith("upper end")).split("R* <= ", 1)[1]
    return wall, run, upper


def per_trial(system, disturbances: np.ndarray) -> tuple[float, list]:
    """Mean wall seconds of one trial and the results, trials run one at a time."""
    t0 = time.perf_counter()
    results = [system.run_trial(d) for d in disturbances]
    return (time.perf_counter() - t0) / len(disturbances), results


def bare_mujoco(system, push: np.ndarray, steps: int, data: mujoco.MjData) -> None:
    """A plain MuJoCo loop over the same trial: restore, the push for push_duration, ``steps`` steps."""
    m = system.robot.model
    base = system.robot.body_ids[0]
    push_steps = round(system.settings["push_duration"] / system.dt)
    mujoco.mj_setState(m, data, system._start, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    data.qacc_warmstart[:] = 0.0
    for k in range(steps):
        data.xfrc_applied[base, :2] = push if k < push_steps else 0.0
        mujoco.mj_step(m, data)
    data.xfrc_applied[:] = 0.0


def loop_ratio(system, disturbances: np.ndarray, repeats: int) -> tuple[float, float, int]:
    """Steps/s of the framework (one trial at a time) and of the bare loop, interleaved."""
    steps = [round(r.sim_duration / system.dt) for r in system.run_batch(disturbances)]
    data = mujoco.MjData(system.robot.model)
    ours, bare = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for d in disturbances:
            system.run_trial(d)
        ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for d, n in zip(disturbances, steps, strict=True):
            bare_mujoco(system, d, n, data)
        bare.append(time.perf_counter() - t0)
    total = sum(steps)
    return total / min(ours), total / min(bare), total


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small minRad (4 samples, 3 iterations) and a 5x5 grid")
    ap.add_argument("--grid", type=int, default=None, help="grid nodes per dimension (default 7, quick 5)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    n = args.grid or (5 if args.quick else 7)
    extra = ["--samples", "4", "--iterations", "3"] if args.quick else []
    print(f"load average at start: {load()}")

    print("1. minRad on laikago_push end to end (CLI, 1 worker, its defaults, every trial logged)")
    walls = {}
    for engine, name in (("mujoco", "laikago_push_mujoco"), ("pybullet", "laikago_push")):
        wall, run, upper = minrad_cli(name, extra)
        walls[engine] = (wall, run)
        print(f"   {engine:8s} {wall:7.2f} s  {run} trials run  {run / wall:6.1f} trials/s   R* <= {upper}")
    (wm, rm), (wb, rb) = walls["mujoco"], walls["pybullet"]
    print(f"   MuJoCo / pybullet: {wb / wm:.1f}x wall, {(rm / wm) / (rb / wb):.1f}x trials/s (goal >= 5x)")

    mj = build_system(load_experiment("laikago_push_mujoco"))
    pb = build_system(load_experiment("laikago_push"))
    trials = grid(mj, n)
    mj.run_batch(trials[:2])                    # compiled code loaded before timing
    print(f"2. per trial, a {n}x{n} grid of laikago_push trials, one at a time (mean)")
    t_mj, r_mj = per_trial(mj, trials)
    t_pb, r_pb = per_trial(pb, trials)
    t0 = time.perf_counter()
    mj.run_batch(trials)
    t_batch = (time.perf_counter() - t0) / len(trials)
    same = sum(a.recovered == b.recovered for a, b in zip(r_mj, r_pb, strict=True))
    print(f"   pybullet {t_pb * 1e3:7.1f} ms   MuJoCo {t_mj * 1e3:6.1f} ms   ratio {t_pb / t_mj:.1f}x (goal >= 10x)   "
          f"MuJoCo batch {t_batch * 1e3:.1f} ms/trial   labels agree {same}/{len(trials)}")

    print("3. MuJoCo trial loop vs a bare MuJoCo loop (same trials, same steps)")
    ours, bare, total = loop_ratio(mj, trials, args.repeats)
    print(f"   framework {ours:8.0f} steps/s   bare {bare:8.0f} steps/s   ratio {ours / bare:.2f}x (goal >= 0.8)   "
          f"{total} steps, sim s per wall s {ours * mj.dt:.1f}")
    mj.close()
    pb.close()
    print(f"load average at end: {load()}")


if __name__ == "__main__":
    main()
