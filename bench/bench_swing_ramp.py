"""How R* of a ground-shake experiment depends on where the shaking ends: minRad at the
experiment's defaults for every shake duration and fade-out (``shake_duration``,
``shake_ramp_periods``), and the label of one shake (the critical one at the defaults, or
``--shake A F``) over the same durations.

A shake cut off abruptly leaves the robot in whatever phase of its rocking the cut finds, so
near the boundary a label can flip with the duration; fading the shaking out over its last
periods lets the rocking die down with the drive. The numbers go to docs/bullet.md.

    ./run.sh -- python bench/bench_swing_ramp.py [--experiment laikago_swing_mujoco] [--workers 2]
        [--ramps 0 1 2] [--durations 1.6 1.8 2.0 2.2 2.4 2.6] [--set key=value ...] [--json out.json]
"""

from __future__ import annotations

import argparse
import functools
import json
import time

import numpy as np

from robustness_ros.core.evaluation import make_pool
from robustness_ros.core.minrad.run import run_experiment_minrad
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

print = functools.partial(print, flush=True)  # noqa: A001


def value(text: str):
    """A ``--set`` value: null, a number or a string."""
    if text in ("null", "none", "None"):
        return None
    try:
        return float(text)
    except ValueError:
        return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="laikago_swing_mujoco")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--ramps", type=float, nargs="+", default=[0.0, 1.0, 2.0])
    ap.add_argument("--durations", type=float, nargs="+", default=[1.6, 1.8, 2.0, 2.2, 2.4, 2.6])
    ap.add_argument("--shake", type=float, nargs=2, metavar=("AMPLITUDE", "FREQUENCY"),
                    help="the shake whose label is followed (default: the critical one at the defaults)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="experiment override")
    ap.add_argument("--json", help="write the numbers here")
    args = ap.parse_args()
    base = {k: value(v) for k, v in (item.split("=", 1) for item in args.set)}
    rows = []
    with make_pool(args.workers) as pool:
        for ramp in args.ramps:
            for duration in args.durations:
                over = {**base, "system.settings.shake_duration": duration, "system.settings.shake_ramp_periods": ramp}
                t0 = time.perf_counter()
                result = run_experiment_minrad(load_experiment(args.experiment, over), pool)
                rows.append({"ramp": ramp, "duration": duration, "r_hi": result.radius_upper, "r_lo": result.radius,
                             "critical": None if result.closest_failure is None else
                             [round(float(v), 5) for v in result.closest_failure],
                             "sims": result.simulations, "wall": time.perf_counter() - t0})
                print(f"ramp {ramp:g} periods, {duration:g} s: R_hi {result.radius_upper:.4f} R_lo {result.radius:.4f} "
                      f"critical {rows[-1]['critical']} ({result.simulations} sims, {rows[-1]['wall']:.1f} s)")
    shake = args.shake
    if shake is None:
        default = [r for r in rows if r["ramp"] == args.ramps[0] and r["duration"] == args.durations[0]][0]
        shake = default["critical"]
    shake = [float(v) for v in shake]
    labels = {}
    system = build_system(load_experiment(args.experiment, {**base, "parameters": None}))
    try:
        for ramp in args.ramps:
            row = []
            for duration in np.round(np.arange(args.durations[0], args.durations[-1] + 1e-9, 0.1), 2):
                system.settings["shake_duration"], system.settings["shake_ramp_periods"] = float(duration), ramp
                row.append("R" if system.run_trial(np.asarray(shake, dtype=float)).recovered else "F")
            labels[ramp] = "".join(row)
            print(f"shake {shake}: ramp {ramp:g}: {' '.join(row)} (durations {args.durations[0]}-{args.durations[-1]} s "
                  "by 0.1)")
    finally:
        system.close()
    for ramp in args.ramps:
        his = [r["r_hi"] for r in rows if r["ramp"] == ramp]
        print(f"ramp {ramp:g}: R_hi over the durations {min(his):.4f}-{max(his):.4f} (spread {max(his) - min(his):.4f})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"experiment": args.experiment, "set": base, "rows": rows, "shake": list(shake),
                       "labels": labels}, fh, indent=2)


if __name__ == "__main__":
    main()
