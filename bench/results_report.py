"""docs/results.md from one command: the seed's optimisation examples, grid and CMA-ES side by side.

    flock /work/wt/.suite.lock ./run.sh -- python bench/results_report.py [--systems ode|laikago|all]
        [--workers 2] [--out docs/results.md]

Per system (van der Pol, mass-spring, forced pendulum, cloth: the ODE examples, the last two
with limit cycles as attractors; Laikago push, drop and swing on the MuJoCo twins) it runs a
grid and CMA-ES at the same budget of robustness evaluations, the same minRad settings and
the same seed, each ending with its held-out validation (the best design and the default
re-measured with fresh seeds and twice the samples: core/optimize/validation.py), and writes
a table row per method, a short reading of what changed, and the figures (grid landscape,
CMA-ES path over it for 2-D P, held-out validation) into docs/results/. Settings are chosen
to keep the whole ODE part within minutes on 2 shared cores; the numbers it prints are what
it measured, with the load.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from robustness_ros.core.evaluation import make_pool
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.optimize.run import optimize_experiment

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class System:
    experiment: str
    title: str
    group: str       # "ode" or "laikago"
    attractor: str   # what the system settles to
    reading: str     # what the design parameters do, physically (the numbers follow from the run)


SYSTEMS = (
    System("van_der_pol", "van der Pol (time-reversed)", "ode", "fixed point (origin)",
           "R* is the distance from the origin to the unstable cycle that bounds its basin; mu sets that "
           "cycle's shape in the (position, velocity) plane, so it moves the nearest point of the boundary."),
    System("mass_spring", "mass on a softening spring", "ode", "fixed point (rest)",
           "from rest the mass recovers iff |x0| < a (the barrier); stiffness and damping decide how much "
           "initial velocity carries it over a barrier, so they shape the basin along the velocity axis."),
    System("forced_pendulum", "forced pendulum", "ode", "limit cycle (forced, 4 phases)",
           "a disturbance fails when it sends the pendulum over the top at any of four phases of the forcing; "
           "damping drains the kick, a larger forcing amplitude swings the cycle closer to the top."),
    System("cloth", "inverted cloth on a shaken bar", "ode", "limit cycle (Kapitza, 4 phases)",
           "the upright cloth is held up by the vibration alone; the drive amplitude sets how stiff that "
           "effective restoring force is (too little: it falls, too much: the upright cycle turns unstable), "
           "drag damps the flutter a push starts."),
    System("laikago_push_mujoco", "Laikago push (MuJoCo)", "laikago", "fixed point (standing)",
           "a push is absorbed by the stance: a stiffer kp and a lower, wider stance keep the base up."),
    System("laikago_drop_mujoco", "Laikago drop (MuJoCo)", "laikago", "fixed point (standing)",
           "a drop is absorbed by the legs' stiffness and damping at touch-down, and the toe offset moves the "
           "support polygon under the centre of mass the landing tips about."),
    System("laikago_swing_mujoco", "Laikago swing (MuJoCo)", "laikago", "fixed point (standing on a shaken floor)",
           "a shaken floor is resisted by friction and mass; kp changes little once the feet slip."),
)

# (samples, iterations) per group, and the grid nodes per parameter for 1-, 2-, 3-D P
MINRAD = {"ode": (8, 5), "laikago": (4, 4)}
GRID_NODES = {1: 8, 2: 3, 3: 2}
POPSIZE = {1: 4, 2: 3, 3: 4}  # CMA-ES generations of this size fill exactly the grid's budget
VALIDATION = {"validate_top": 1, "validate_seeds": 2}
SEED = 0


def _fmt(values: dict) -> str:
    return ", ".join(f"{k} {v:.4g}" for k, v in values.items())


def run_system(system: System, pool, figures: Path, work: Path) -> dict:
    """Grid and CMA-ES at equal budgets on one system; the figures copied to ``figures``."""
    exp = load_experiment(system.experiment)
    dim = exp.parameters.dim
    samples, iterations = MINRAD[system.group]
    nodes = GRID_NODES[dim]
    budget = nodes ** dim
    common = dict(samples=samples, iterations=iterations, seed=SEED, log_mode="off", budget=budget, **VALIDATION)
    runs = {}
    t = time.monotonic()
    runs["grid"] = optimize_experiment(exp, pool, out=work / f"{exp.name}-grid", method="grid", resolution=nodes,
                                       **common)
    runs["grid"].wall = time.monotonic() - t
    t = time.monotonic()
    runs["cmaes"] = optimize_experiment(exp, pool, out=work / f"{exp.name}-cmaes", method="cmaes",
                                        popsize=POPSIZE[dim], landscape=runs["grid"].landscape, **common)
    runs["cmaes"].wall = time.monotonic() - t
    figs = {}
    for method, result in runs.items():
        for kind, path in result.plots.items():
            if kind == "convergence":
                continue
            target = figures / f"{exp.name}_{method}_{kind}.png"
            shutil.copyfile(path, target)
            figs[f"{method} {kind}"] = target
    return {"system": system, "experiment": exp, "budget": budget, "runs": runs, "figures": figs,
            "samples": samples, "iterations": iterations}


def _space(exp) -> str:
    return ", ".join(f"{d.name} [{d.lower:g}, {d.upper:g}]{(' ' + d.unit) if getattr(d, 'unit', '') else ''}"
                     for d in exp.space.dimensions)


def _held(d) -> str:
    lo, hi = d.lower, d.upper
    failed = sum(1 for r, u in zip(d.radius, d.radius_upper, strict=True) if r == u == 0.0) if d.errors else 0
    note = f" ({failed} of {len(d.radius)} seeds not evaluated, R* 0 there: {_why(d.errors[0])})" if failed else ""
    return f"{lo.mean:.3f} [{lo.min:.3f}, {lo.max:.3f}] / {hi.mean:.3f}{note}"


def _why(error: str) -> str:
    return "the attractor check refused the settled state" if "not an attractor" in error else error[:80]


def _changes(runs: dict, exp) -> str:
    """Per method, its best design's parameters against the default's, as shares of their range."""
    parts = []
    for method, r in runs.items():
        best = r.validation.best.parameters
        moved = [f"{p.name} {p.default:.4g} -> {best[p.name]:.4g} ({(best[p.name] - p.default) / (p.upper - p.lower):+.0%} "
                 "of its range)" for p in exp.parameters.parameters if p.name in best]
        parts.append(f"{method}: " + ", ".join(moved))
    return "; ".join(parts)


def system_section(row: dict, docs: Path) -> list[str]:
    s, exp = row["system"], row["experiment"]
    runs = row["runs"]
    default = runs["grid"].validation.designs[runs["grid"].validation.default]
    lines = [f"### {s.title} (`{exp.name}`)", "",
             f"Attractor: {s.attractor}. D: {_space(exp)}. P: "
             + ", ".join(f"{p.name} [{p.lower:g}, {p.upper:g}] (default {p.default:g})" for p in exp.parameters.parameters)
             + f". Budget {row['budget']} evaluations per method, n_s = {row['samples']}, n_i = {row['iterations']}, "
             f"seed {SEED}; held-out: {len(runs['grid'].validation.seeds)} fresh seeds x "
             f"{runs['grid'].validation.samples} samples.", "",
             f"Default design: held-out R* {_held(default)} (lower mean [min, max] / upper mean).", "",
             "| method | best design | in-run R* | held-out R* of the best | held-out improvement over the default | "
             "simulations | wall s |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for method, r in runs.items():
        v = r.validation
        best = v.best
        imp = v.improvement
        improvement = "none (the default measures highest)" if v.recommended == v.default else \
            f"{imp.mean:+.3f} [{imp.min:+.3f}, {imp.max:+.3f}] ({v.designs[v.recommended].label})"
        curse = " (optimistic)" if best.optimistic else ""
        lines.append(f"| {method} | {_fmt(best.parameters)} | {best.in_run:.3f}-{best.in_run_upper:.3f}{curse} | "
                     f"{_held(best)} | {improvement} | {r.simulations + v.simulations} | {r.wall:.0f} |")
    g, c = (runs[m].validation.best for m in ("grid", "cmaes"))
    tolerance = 2 * runs["grid"].validation.resolution + max(g.lower.max - g.lower.min, c.lower.max - c.lower.min)
    agree = abs(g.lower.mean - c.lower.mean) <= tolerance
    lines += ["", f"Reading: {s.reading} The held-out R* of grid's and CMA-ES's best designs are "
              f"{g.lower.mean:.3f} and {c.lower.mean:.3f}: "
              + ("within" if agree else "farther apart than")
              + f" {tolerance:.3f} (two resolution steps plus their spread over seeds) of each other, so the two "
              + ("searches verify each other" if agree else "searches do not verify each other at this budget")
              + f"; the default's is {default.lower.mean:.3f}.", ""]
    lines += [f"What the optimisers changed: {_changes(runs, exp)}.", ""]
    edge = exp.minrad.max_radius
    if all(d.lower.min >= edge for d in (default, g, c)):
        lines += [f"Nothing failed within D at the default or at either best design (every held-out R* is at the "
                  f"edge of D, max_radius = {edge:g}): at these bounds this test cannot tell designs apart, so no "
                  "optimiser can improve it; widening D is what would let it measure them.", ""]
    for name, path in row["figures"].items():
        lines.append(f"![{exp.name} {name}]({path.relative_to(docs).as_posix()})")
    lines.append("")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--systems", choices=("ode", "laikago", "all"), default="all")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "docs" / "results.md"))
    ap.add_argument("--only", nargs="*", help="these experiments only (a trial run; not for docs/results.md)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    docs = out.parent
    figures = docs / "results"
    figures.mkdir(parents=True, exist_ok=True)
    chosen = [s for s in SYSTEMS if args.systems in ("all", s.group) and (not args.only or s.experiment in args.only)]
    load = os.getloadavg()
    t0 = time.monotonic()
    rows = []
    with tempfile.TemporaryDirectory() as work, make_pool(args.workers) as pool:
        for system in chosen:
            t = time.monotonic()
            rows.append(run_system(system, pool, figures, Path(work)))
            print(f"{system.experiment}: {time.monotonic() - t:.0f} s", file=sys.stderr, flush=True)
    total = time.monotonic() - t0
    missing = [s.experiment for s in SYSTEMS if s not in chosen]
    lines = ["# Results: design optimisation on the seed's systems", "",
             f"Generated by `./run.sh -- python bench/results_report.py --systems {args.systems}"
             + (f" --only {' '.join(args.only)}" if args.only else "") + "` "
             f"({total / 60:.1f} min, {args.workers} workers, load average {load[0]:.1f} at the start, "
             "2 shared cores). Do not edit by hand. Physics: the ODE systems are integrated by the package's "
             "batch integrators; the Laikago rows run on the MuJoCo twins (`*_mujoco`).", "",
             "Per system, grid and CMA-ES get the same budget of robustness evaluations, the same minRad "
             "settings and seed, and end with the held-out validation (docs/optimization.md): the best design "
             "and the default re-measured with fresh seeds and twice the samples. In-run R* is the best "
             "candidate's bracket during the search (optimistic: above every held-out lower end). Held-out R* "
             "is lower end mean [min, max] / upper end mean over the seeds; the improvement is paired per seed.",
             ""]
    if missing:
        lines += [f"Not run in this generation: {', '.join(missing)} (`--systems all` runs them).", ""]
    for row in rows:
        lines += system_section(row, docs)
    out.write_text("\n".join(lines))
    print(f"wrote {out} in {total:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
