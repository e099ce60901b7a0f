"""Which time step each ODE experiment needs: the largest dt whose brute-force labels match a
fine reference, at the default design and at every corner of the parameter space P.

    ./run.sh -- python bench/dt_study.py [experiment ...] [--res 100] [--ref 0.001] [--json DIR]

For each experiment, a res x res grid over normalised D (the nodes of ``robustness grid``) is
run at the reference dt and at every admissible candidate dt, each settling on its own.
A candidate is admissible when t_max, attractor.window, attractor.settle_time and (for a
limit cycle) attractor.period are whole multiples of it, the window holds at least
MIN_WINDOW_STEPS steps and a driven period at least MIN_PERIOD_STEPS, so "stays within eps for
the window" and the phase-aligned cycle are sampled, not guessed. A label is "recovered" or the
failure reason. A node whose outcome is late in both runs (a timeout, or recovered within the
last attractor.window before t_max) is left out of the comparison: whether it makes the
horizon is decided by a hair in any run, not by the time step (slow cycles, mu = 0.2); so is a
node that times out in one run and fails in the other (neither recovers; whether the upright
cloth's chaotic flutter topples it before t_max is decided by a hair too). So is a
node the finest candidate (2 x the reference dt) already labels differently from the
reference: the reference has not resolved it (a peak that grazes a failure threshold), and it
is left out too. Chosen:
the largest admissible dt that, like every smaller candidate, gives the reference labels at
every parameter point. docs/ode_systems.md has the table; test/core/test_time_steps.py keeps
the check on a coarse grid.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

from robustness_ros.core.analysis.brute_force import grid_axes
from robustness_ros.core.model.experiment import ExperimentError, load_experiment
from robustness_ros.core.systems import build_system

EXPERIMENTS = ["pendulum", "forced_pendulum", "van_der_pol", "van_der_pol_workspace", "mass_spring", "ellipsoid", "cloth"]
CANDIDATES = [0.000625, 0.00125, 0.002, 0.0025, 0.004, 0.005, 0.008, 0.01, 0.0125, 0.02, 0.025, 0.04, 0.05, 0.0625, 0.1, 0.125, 0.2,
              0.25]
MIN_WINDOW_STEPS = 10
MIN_PERIOD_STEPS = 20


def whole(x: float, dt: float) -> bool:
    return abs(x / dt - round(x / dt)) < 1e-9 * max(1.0, x / dt)


def admissible(experiment, dt: float) -> bool:
    att = experiment.attractor
    times = [experiment.system.t_max, att.window, att.settle_time]
    if att.type == "limit_cycle":
        times.append(att.period)           # the experiment checks it, nominal or not
        driven = experiment.system.type != "van_der_pol"  # autonomous: no forcing period to sample
        if driven and att.period / dt < MIN_PERIOD_STEPS - 1e-9:
            return False
    return all(whole(t, dt) for t in times) and att.window / dt >= MIN_WINDOW_STEPS - 1e-9


def parameter_points(experiment) -> list[dict]:
    """The default design and every corner of P."""
    params = experiment.parameters.parameters
    points = [experiment.parameters.defaults()]
    for corner in itertools.product(*[(p.lower, p.upper) for p in params]):
        points.append({p.name: float(v) for p, v in zip(params, corner, strict=True)})
    return points


def labels(name: str, dt: float, point: dict, nodes: np.ndarray, base: dict) -> tuple[np.ndarray, np.ndarray] | str:
    """Labels and which nodes were late (timed out, or recovered in the horizon's last window)."""
    try:
        system = build_system(load_experiment(name, {**base, "system.dt": dt}))
        system.set_parameters(point)
    except ExperimentError as exc:
        return f"settling failed: {exc}"
    results = system.run_batch(nodes)
    late_from = system.t_max - system.experiment.attractor.window - 1e-9
    late = np.array([r.reason == "timeout" or (r.recovered and r.sim_duration >= late_from) for r in results])
    return np.array([r.reason or "recovered" for r in results]), late


def horizon_decided(a: np.ndarray, b: np.ndarray, late_a: np.ndarray, late_b: np.ndarray) -> np.ndarray:
    """Nodes whose labels may differ by the horizon alone: late in both runs, or a timeout in
    one and a failure in the other."""
    return (late_a & late_b) | ((a == "timeout") & (b != "recovered")) | ((b == "timeout") & (a != "recovered"))


def differences(got, ref) -> int | str:
    """Nodes labelled differently, leaving out those late in both runs and those the reference
    has not resolved."""
    if isinstance(got, str):
        return got
    (labels_got, late_got), (labels_ref, late_ref, unresolved) = got, ref
    return int(((labels_got != labels_ref) & ~horizon_decided(labels_got, labels_ref, late_got, late_ref)
                & ~unresolved).sum())


def study(name: str, res: int, ref_dt: float, base: dict) -> dict:
    experiment = load_experiment(name, base or None)
    u0, u1 = grid_axes(experiment.space, res)
    nodes = experiment.space.to_physical(np.array([[a, b] for a in u0 for b in u1]))
    points = parameter_points(experiment)
    t0 = time.perf_counter()
    reference = [labels(name, ref_dt, p, nodes, base) for p in points]
    for p, r in zip(points, reference, strict=True):
        if isinstance(r, str):
            print(f"{name}: left out {p}, where the experiment does not settle at all (reference dt): {r}")
    points, reference = zip(*[(p, r) for p, r in zip(points, reference, strict=True) if not isinstance(r, str)],
                            strict=True)
    unresolved = []
    for p, (ref_labels, ref_late) in zip(points, reference, strict=True):
        got = labels(name, 2 * ref_dt, p, nodes, base)   # a reference that is not resolved there
        unresolved.append(np.zeros(len(nodes), bool) if isinstance(got, str) else
                          (got[0] != ref_labels) & ~horizon_decided(got[0], ref_labels, got[1], ref_late))
    reference = [(ref_labels, ref_late, u) for (ref_labels, ref_late), u in zip(reference, unresolved, strict=True)]
    print(f"{name}: {len(nodes)} nodes x {len(points)} parameter points, reference dt {ref_dt} "
          f"({time.perf_counter() - t0:.0f} s), configured dt {experiment.system.dt}; nodes the reference has not "
          f"resolved (left out) {[int(u.sum()) for u in unresolved]}", flush=True)
    rows = []
    for dt in CANDIDATES:
        if dt <= ref_dt or not admissible(experiment, dt):
            continue
        t0 = time.perf_counter()
        diffs = []
        for p, ref in zip(points, reference, strict=True):
            diffs.append(differences(labels(name, dt, p, nodes, base), ref))
        rows.append({"dt": dt, "differences": diffs})
        print(f"  dt {dt:<7g} labels differing per parameter point {diffs} ({time.perf_counter() - t0:.0f} s)",
              flush=True)
    clean = [r["dt"] for r in itertools.takewhile(lambda r: all(d == 0 for d in r["differences"]), rows)]
    chosen = max(clean) if clean else None
    print(f"  -> largest dt matching the reference everywhere (and every smaller candidate too): {chosen}",
          flush=True)
    return {"experiment": name, "res": res, "reference_dt": ref_dt, "points": list(points), "rows": rows,
            "chosen": chosen, "configured": experiment.system.dt}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("experiments", nargs="*", default=EXPERIMENTS)
    ap.add_argument("--res", type=int, default=100, help="grid nodes per dimension (cloth: at most 30)")
    ap.add_argument("--ref", type=float, default=0.001, help="reference dt")
    ap.add_argument("--json", metavar="DIR", help="write <experiment>.json there")
    args = ap.parse_args()
    for name in args.experiments:
        res = min(args.res, 30) if name == "cloth" else args.res
        out = study(name, res, args.ref, {})
        if args.json:
            Path(args.json).mkdir(parents=True, exist_ok=True)
            (Path(args.json) / f"{name}.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
