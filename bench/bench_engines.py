"""R* across engines: each Laikago experiment at its defaults on pybullet and on MuJoCo, a
brute-force map from both drawn over each other, and minRad's two ends from both.

Per experiment: a 15 x 15 grid of D on each engine (every node simulated), the nodes whose
label differs, minRad (the experiment's defaults: 16 samples, 6 iterations, seed 0) on each
engine, and a picture ``docs/img/engines_<experiment>.png`` (both maps, both engines'
certified R_hi and critical disturbances). The numbers go to stdout as a table and to
``--json`` for docs/engines.md.

    ./run.sh -- python bench/bench_engines.py [--resolution 15] [--workers 2] [--experiments laikago_push ...]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import time
from pathlib import Path

import numpy as np

from robustness_ros.core.analysis.brute_force import grid_map
from robustness_ros.core.analysis.plots import _pyplot, _save, radius_curve
from robustness_ros.core.evaluation import ExperimentSystemFactory, ProcessPool
from robustness_ros.core.minrad.run import run_experiment_minrad
from robustness_ros.core.model.experiment import load_experiment

print = functools.partial(print, flush=True)  # noqa: A001

EXPERIMENTS = ["laikago_push", "laikago_drop", "laikago_swing"]
ENGINES = {"pybullet": "", "mujoco": "_mujoco"}
COLOURS = {"pybullet": "tab:blue", "mujoco": "tab:purple"}


def measure(name: str, resolution: int, pool) -> dict:
    """The grid and minRad of one experiment on one engine."""
    exp = load_experiment(name)
    factory = ExperimentSystemFactory.from_experiment(exp)
    evaluate = functools.partial(pool.evaluate, factory, parameters=exp.parameters.defaults())
    t0 = time.perf_counter()
    grid = grid_map(evaluate, exp.space, resolution)
    grid_wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = run_experiment_minrad(exp, pool)
    return {"grid": grid, "grid_wall": grid_wall, "minrad_wall": time.perf_counter() - t0, "result": result,
            "space": exp.space}


def plot_overlay(name: str, runs: dict, path: Path) -> None:
    """Both engines' maps over each other with their certified R_hi and critical disturbances."""
    plt = _pyplot()
    pb, mj = runs["pybullet"]["grid"], runs["mujoco"]["grid"]
    s0, s1 = pb.physical_axes
    x, y = np.meshgrid(s0, s1, indexing="ij")
    fig, ax = plt.subplots(figsize=(6.8, 5.4))
    kinds = [(pb.recovered & mj.recovered, "o", "tab:green", "recovers in both"),
             (~pb.recovered & ~mj.recovered, "x", "tab:red", "fails in both"),
             (pb.recovered & ~mj.recovered, "^", COLOURS["mujoco"], "fails in MuJoCo only"),
             (~pb.recovered & mj.recovered, "v", COLOURS["pybullet"], "fails in pybullet only")]
    for mask, marker, colour, label in kinds:
        if mask.any():
            ax.scatter(x[mask], y[mask], s=22 if marker in "^v" else 12, c=colour, marker=marker,
                       label=f"{label} ({int(mask.sum())})")
    space = runs["pybullet"]["space"]
    for engine, run in runs.items():
        result = run["result"]
        if result.closest_failure is None:
            continue
        hi = radius_curve(space, result.radius_upper)
        ax.plot(hi[:, 0], hi[:, 1], "-", c=COLOURS[engine], lw=1.5, label=f"{engine} R_hi = {result.radius_upper:.3f}")
        ax.plot([result.closest_failure[0]], [result.closest_failure[1]], "*", ms=13, c=COLOURS[engine],
                markeredgecolor="k")
    d0, d1 = space.dimensions
    ax.set_xlabel(f"{d0.name} [{d0.unit}]" if d0.unit else d0.name)
    ax.set_ylabel(f"{d1.name} [{d1.unit}]" if d1.unit else d1.name)
    ax.set_title(f"{name}: pybullet and MuJoCo at the defaults ({pb.recovered.shape[0]}x{pb.recovered.shape[1]})")
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
    _save(plt, fig, path)


def summary(name: str, engine: str, run: dict) -> dict:
    r, grid = run["result"], run["grid"]
    return {"experiment": name, "engine": engine, "radius_upper": r.radius_upper, "radius_lower": r.radius,
            "closest_failure": None if r.closest_failure is None else [float(v) for v in r.closest_failure],
            "simulations": r.simulations, "grid_recovered": int(grid.recovered.sum()), "grid_nodes": grid.recovered.size,
            "grid_closest_failure": grid.closest_failure_norm, "grid_wall_s": run["grid_wall"],
            "minrad_wall_s": run["minrad_wall"]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiments", nargs="*", default=EXPERIMENTS)
    ap.add_argument("--resolution", type=int, default=15)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--img", default="docs/img", help="folder of the overlay pictures")
    ap.add_argument("--json", default=None, help="write the numbers here")
    args = ap.parse_args(argv)
    print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    rows = []
    with ProcessPool(args.workers) as pool:
        for name in args.experiments:
            runs = {engine: measure(name + suffix, args.resolution, pool) for engine, suffix in ENGINES.items()}
            pb, mj = runs["pybullet"]["grid"], runs["mujoco"]["grid"]
            differ = int((pb.recovered != mj.recovered).sum())
            print(f"\n{name}: {differ} of {pb.recovered.size} grid labels differ "
                  f"(fail only in MuJoCo {int((pb.recovered & ~mj.recovered).sum())}, "
                  f"only in pybullet {int((~pb.recovered & mj.recovered).sum())})")
            for engine, run in runs.items():
                s = summary(name, engine, run)
                s["labels_differ"] = differ
                rows.append(s)
                cf = s["closest_failure"]
                print(f"   {engine:8s} R* <= {s['radius_upper']:.4f} (certified: {cf}), lower end {s['radius_lower']:.4f}, "
                      f"{s['simulations']} sims in {s['minrad_wall_s']:.1f} s; grid {s['grid_recovered']}/"
                      f"{s['grid_nodes']} recover, closest failing node |u| = {s['grid_closest_failure']}, "
                      f"{s['grid_wall_s']:.1f} s")
            path = Path(args.img) / f"engines_{name}.png"
            plot_overlay(name, runs, path)
            print(f"   map: {path}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
