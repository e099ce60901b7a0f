"""Every built-in experiment's answers, dumped and compared bit for bit: does a change keep them?

A refactoring that claims "same seeds, same answers" is checked here: each case runs one of
the package's entry points (the CLI's ``minrad``, ``grid`` and ``optimize``, the Python API
``estimate_min_radius`` and ``run_experiment_minrad``, and a MinRad goal to a real
``minrad_server`` over DDS) and dumps every field of its result (both ends, history, counts,
closest failure, warnings, profile, phases ...) and every record its log holds (trials,
iterations, summary, run warnings) to JSON. Floats are kept exactly (JSON round-trips a
float's repr), so ``--check`` reports any bit that moved.

    python bench/compare_results.py --save build/results.json     # before the change
    python bench/compare_results.py --check build/results.json    # after it: prints every difference
    python bench/compare_results.py --check build/results.json --only pendulum
    python bench/compare_results.py --check build/results.json --intended 'REGEX'  # a known change, named

What is left out, because it is not an answer: wall times, time stamps, file paths, and with
more than one worker what depends on timing (``simulations_total``, the trials that ran past a
batch's deciding failure or ahead of need, and the trial ids, which number those too). Laikago runs other than
``laikago_push`` use fewer samples and iterations to keep the whole run to a few minutes.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
NOT_ANSWERS = {"log_path", "wall_duration", "elapsed", "run_dir", "report_path", "plot", "start_ns", "end_ns",
               "path", "file", "command", "package_version", "started", "time", "plots", "experiment_source"}
TIMING = {"simulations_total"}  # with several workers: how many trials started depends on timing

# --------------------------------------------------------------------------------------
# plain data


def plain(value, drop=frozenset()):
    """JSON-ready, exact: arrays to lists, numpy scalars to Python, keys in ``drop`` left out."""
    if isinstance(value, dict):
        return {str(k): plain(v, drop) for k, v in value.items() if k not in drop}
    if isinstance(value, (list, tuple)):
        return [plain(v, drop) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist(), drop)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else repr(v)
    if hasattr(value, "__dataclass_fields__"):
        return plain({k: getattr(value, k) for k in value.__dataclass_fields__}, drop)
    return value


def log_records(path, timing_free: bool = True) -> dict:
    """What a run's MCAP log holds: trials (counted, and the not-counted ones unless they
    depend on timing), iterations, summary, run warnings."""
    from robustness_ros.core.logs import open_log

    with open_log(path) as log:  # trial ids number the not-counted trials too: with them they depend on timing
        trials = [[t.trial_id if timing_free else None, t.iteration, t.radius, t.names, t.normalized, t.physical,
                   t.recovered, t.reason, t.sim_duration, t.phase, t.counted]
                  for t in log.trials if t.counted or timing_free]
        return plain({"trials": trials, "iterations": log.iterations, "summary": log.result,
                      "run_warnings": log.run_info.warnings, "parameters": log.run_info.parameters,
                      "seed": log.run_info.seed, "mode": log.mode}, NOT_ANSWERS)


def cli(*args: str, env: dict | None = None, quiet: bool = True) -> dict:
    """Run ``robustness ARGS --json`` and return its JSON."""
    flags = ["--json", "--quiet"] if quiet else ["--json"]
    proc = subprocess.run([sys.executable, "-m", "robustness_ros.cli", *args, *flags], cwd=ROOT,
                          capture_output=True, text=True, env=env or dict(os.environ), check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"robustness {' '.join(args)} exited {proc.returncode}: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout)


# --------------------------------------------------------------------------------------
# the cases


def minrad_cli(experiment: str, *flags: str, workers: int = 1):
    """``robustness minrad`` with its log (records only) read back."""
    def run(tmp: Path) -> dict:
        out = cli("minrad", experiment, "--workers", str(workers), "--log-mode", "trials", "--log-dir", str(tmp),
                  *flags)
        timing_free = workers == 1
        drop = NOT_ANSWERS if timing_free else NOT_ANSWERS | TIMING
        return {"result": plain(out, drop), "log": log_records(out["log_path"], timing_free)}
    return run


def grid_cli(experiment: str, resolution: int, *flags: str):
    def run(tmp: Path) -> dict:
        return plain(cli("grid", experiment, "--resolution", str(resolution), "--workers", "1", *flags), NOT_ANSWERS)
    return run


def optimize_cli(experiment: str, *flags: str):
    """``robustness optimize`` (one worker): the result, and every candidate's log."""
    def run(tmp: Path) -> dict:
        out_dir = tmp / "opt"
        out = cli("optimize", experiment, "--workers", "1", "--out", str(out_dir), "--log-mode", "trials", *flags)
        logs = {p.name: log_records(p) for p in sorted(out_dir.rglob("candidate-*.mcap"))}
        report = json.loads((out_dir / "result.json").read_text())
        return {"result": plain(out, NOT_ANSWERS), "report": plain(report, NOT_ANSWERS), "candidate_logs": logs}
    return run


def ball(s) -> bool:
    """Recovers inside an ellipsoid (semi-axes 0.45 x (3, 2, 1, 1) in physical units)."""
    s = np.asarray(s, dtype=float)
    return bool((s[0] / 3.0) ** 2 + (s[1] / 2.0) ** 2 + (s[2:] ** 2).sum() < 0.45 ** 2)


def half_space_batch(points):
    """Vectorised: recovers below the plane 0.6 x + 0.8 y = 0.5 (normalised = physical here)."""
    points = np.asarray(points, dtype=float)
    return 0.6 * points[:, 0] + 0.8 * points[:, 1] < 0.5


def api_estimate(dim: int, workers: int, batch: bool = False, **settings):
    def run(tmp: Path) -> dict:
        from robustness_ros import Dimension, DisturbanceSpace, estimate_min_radius

        bounds = [3.0, 2.0, 1.0, 1.0]
        space = DisturbanceSpace([Dimension(f"x{i}", -bounds[i], bounds[i]) for i in range(dim)])
        trials, iterations = [], []
        kwargs = {"batch": half_space_batch} if batch else {"recovers": ball}
        result = estimate_min_radius(space=space, workers=workers, on_trial=trials.append,
                                     on_iteration=iterations.append, **kwargs, **settings)
        drop = NOT_ANSWERS if workers == 1 else NOT_ANSWERS | TIMING
        return {"result": plain(result.to_dict(), drop),
                "trials": [plain(t, NOT_ANSWERS | {"info"}) for t in trials], "iterations": plain(iterations)}
    return run


def api_experiment(experiment: str, parameters: dict | None = None, **settings):
    """``run_experiment_minrad`` through a serial pool, every record it hands out."""
    def run(tmp: Path) -> dict:
        from robustness_ros import SerialPool, run_experiment_minrad
        from robustness_ros.core.model.experiment import load_experiment

        trials, iterations, extra = [], [], []
        with SerialPool() as pool:
            result = run_experiment_minrad(load_experiment(experiment), pool, parameters=parameters,
                                           on_trial=trials.append, on_iteration=iterations.append,
                                           on_extra=extra.append, **settings)
        records = {"trials": trials, "extra": extra}
        return {"result": plain(result.to_dict(), NOT_ANSWERS), "iterations": plain(iterations),
                **{k: [plain(t, NOT_ANSWERS | {"info"}) for t in v] for k, v in records.items()}}
    return run


def _claim_domain():
    """A ROS_DOMAIN_ID no test session holds (the test suite's lock files)."""
    for domain in range(100, 0, -1):
        handle = open(os.path.join(tempfile.gettempdir(), f"robustness_ros_domain_{domain}.lock"), "w")  # noqa: SIM115
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError("no free ROS_DOMAIN_ID")


def ros_goals(goals: list[tuple[str, list[str]]]):
    """MinRad goals to a real minrad_server (serial pool, one worker) over DDS; each result message."""
    def run(tmp: Path) -> dict:
        domain, handle = _claim_domain()
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        server = subprocess.Popen([sys.executable, "-m", "robustness_ros.nodes.minrad_server", "--ros-args",
                                   "-p", "backend:=serial", "-p", "workers:=1", "-p", f"log_directory:={tmp}",
                                   "-p", "log_mode:=trials"], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        try:
            out = {}
            for experiment, flags in goals:
                result = cli("send", "minrad", experiment, *flags, env=env, quiet=False)
                out[f"{experiment} {' '.join(flags)}".strip()] = {
                    "result": plain(result, NOT_ANSWERS), "log": log_records(result["log_path"])}
            return out
        finally:
            server.send_signal(signal.SIGINT)
            try:
                server.wait(30)
            except subprocess.TimeoutExpired:
                server.kill()
            handle.close()
    return run


REDUCED = ("--samples", "6", "--iterations", "4")  # Laikago runs other than laikago_push at defaults

CASES = {
    # every built-in experiment at its defaults, seed 0 (the README's table)
    **{f"minrad {name} defaults": minrad_cli(name) for name in (
        "analytic_ball", "bullet_pendulum", "cloth", "ellipsoid", "forced_pendulum", "laikago_push", "mass_spring",
        "pendulum", "van_der_pol", "van_der_pol_workspace")},
    "minrad laikago_drop reduced": minrad_cli("laikago_drop", *REDUCED),
    "minrad laikago_swing reduced": minrad_cli("laikago_swing", *REDUCED),
    # seeds, strategies and settings
    **{f"minrad {name} seed {seed}": minrad_cli(name, "--seed", str(seed))
       for name in ("analytic_ball", "pendulum") for seed in (1, 2)},
    **{f"minrad {name} {strategy}": minrad_cli(name, "--strategy", strategy, "--seed", "3")
       for name in ("analytic_ball", "pendulum", "ellipsoid", "mass_spring", "forced_pendulum")
       for strategy in ("bisection", "adaptive")},
    **{f"minrad laikago_drop {strategy}": minrad_cli("laikago_drop", "--strategy", strategy, *REDUCED)
       for strategy in ("bisection", "adaptive")},
    "minrad laikago_push bisection": minrad_cli("laikago_push", "--strategy", "bisection", *REDUCED),
    "minrad analytic_ball critical settings": minrad_cli(
        "analytic_ball", "--refine-budget", "20", "--verify-samples", "8", "--confidence", "0.9",
        "--max-radius", "0.8", "--samples", "8", "--iterations", "6", "--seed", "5"),
    "minrad pendulum overrides": minrad_cli("pendulum", "--param", "damping=2.0", "--set", "minrad.samples=8",
                                            "--set", "system.t_max=15"),
    "minrad van_der_pol adaptive many": minrad_cli("van_der_pol", "--strategy", "adaptive", "--samples", "4",
                                                   "--iterations", "12"),
    # several workers: the counted answers must not depend on them
    "minrad pendulum workers 2": minrad_cli("pendulum", workers=2),
    "minrad analytic_ball workers 2 bisection": minrad_cli("analytic_ball", "--strategy", "bisection", workers=2),
    "minrad bullet_pendulum workers 2": minrad_cli("bullet_pendulum", "--samples", "8", "--iterations", "5",
                                                   workers=2),
    # brute force
    "grid pendulum 9": grid_cli("pendulum", 9, "--samples", "8", "--iterations", "5"),
    "grid analytic_ball 11 no minrad": grid_cli("analytic_ball", 11, "--no-minrad"),
    "grid bullet_pendulum 5 no minrad": grid_cli("bullet_pendulum", 5, "--no-minrad"),
    # optimisation
    "optimize ellipsoid grid": optimize_cli("ellipsoid", "--method", "grid", "--resolution", "5", "--samples", "8",
                                            "--iterations", "4"),
    "optimize ellipsoid cmaes": optimize_cli("ellipsoid", "--method", "cmaes", "--budget", "12", "--popsize", "4",
                                             "--samples", "8", "--iterations", "5", "--seed", "1"),
    "optimize pendulum cmaes": optimize_cli("pendulum", "--method", "cmaes", "--budget", "8", "--popsize", "4",
                                            "--samples", "6", "--iterations", "4"),
    # the Python API
    **{f"api estimate d{d} workers {w} {s}": api_estimate(d, w, strategy=s, seed=7)
       for d in (2, 3) for w in (1, 2) for s in ("critical", "bisection", "adaptive")},
    "api estimate batch d2": api_estimate(2, 1, batch=True, samples=8, iterations=10),
    "api estimate d4 settings": api_estimate(4, 1, samples=8, iterations=6, max_radius=0.9, confidence=0.8,
                                             refine_budget=30, verify_samples=12, seed=11),
    "api experiment pendulum": api_experiment("pendulum", {"damping": 1.5}, samples=8, iterations=5, seed=2),
    "api experiment analytic_ball adaptive": api_experiment("analytic_ball", strategy="adaptive", seed=4),
    "api experiment ellipsoid bisection": api_experiment("ellipsoid", strategy="bisection", samples=8),
    # the minrad server over DDS
    "ros minrad_server goals": ros_goals([("analytic_ball", []), ("pendulum", ["--strategy", "bisection",
                                                                                "--samples", "8", "--seed", "1"]),
                                           ("mass_spring", ["--strategy", "adaptive", "--iterations", "5"])]),
}


# --------------------------------------------------------------------------------------
# comparing


def differences(old, new, where: str = "") -> list[str]:
    """Every place ``new`` differs from ``old`` (exact: types and float bits)."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new)):
            if k not in new:
                out.append(f"{where}.{k}: missing now (was {json.dumps(old[k])[:120]})")
            elif k not in old:
                out.append(f"{where}.{k}: new (now {json.dumps(new[k])[:120]})")
            else:
                out += differences(old[k], new[k], f"{where}.{k}")
        return out
    if isinstance(old, list) and isinstance(new, list):
        out = [] if len(old) == len(new) else [f"{where}: {len(old)} entries, now {len(new)}"]
        for i, (a, b) in enumerate(zip(old, new, strict=False)):
            out += differences(a, b, f"{where}[{i}]")
        return out
    if type(old) is not type(new) or old != new:
        return [f"{where}: {json.dumps(old)[:120]} -> {json.dumps(new)[:120]}"]
    return []


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--save", metavar="FILE", help="run every case and save the answers")
    mode.add_argument("--check", metavar="FILE", help="run every case and compare with the saved answers")
    mode.add_argument("--list", action="store_true", help="list the cases")
    ap.add_argument("--only", action="append", metavar="TEXT", help="only the cases whose name contains TEXT")
    ap.add_argument("--intended", action="append", default=[], metavar="REGEX",
                    help="a difference the change meant to make (matched against its line): printed as such, "
                         "not counted")
    args = ap.parse_args()
    names = [n for n in CASES if not args.only or any(t in n for t in args.only)]
    if args.list:
        print("\n".join(names))
        return 0
    saved = json.loads(Path(args.check).read_text()) if args.check else {}
    answers, failed, total_diffs, intended_diffs = {}, [], 0, 0
    t_all = time.monotonic()
    for name in names:
        t0 = time.monotonic()
        with tempfile.TemporaryDirectory(prefix="compare_") as tmp:
            try:
                answers[name] = json.loads(json.dumps(CASES[name](Path(tmp))))
            except Exception as exc:  # noqa: BLE001 - a case that breaks is reported, the others still run
                answers[name] = {"error": f"{type(exc).__name__}: {exc}"}
        took = time.monotonic() - t0
        if args.check:
            if name not in saved:
                print(f"[new]   {name} ({took:.1f} s): not in {args.check}")
                continue
            diffs = differences(saved[name], answers[name])
            meant = [d for d in diffs if any(re.search(r, d) for r in args.intended)]
            diffs = [d for d in diffs if d not in meant]
            total_diffs += len(diffs)
            intended_diffs += len(meant)
            print(f"[{'same' if not diffs else 'DIFF'}]  {name} ({took:.1f} s)"
                  + (f", {len(meant)} intended differences" if meant else ""))
            for d in diffs[:40]:
                print(f"          {d}")
            if len(diffs) > 40:
                print(f"          ... and {len(diffs) - 40} more")
            if diffs:
                failed.append(name)
        else:
            status = "error" if "error" in answers[name] else "saved"
            print(f"[{status}] {name} ({took:.1f} s)" + (f": {answers[name]['error']}" if status == "error" else ""))
    if args.save:
        Path(args.save).parent.mkdir(parents=True, exist_ok=True)
        if args.only and Path(args.save).exists():  # re-saving some cases keeps the others
            answers = {**json.loads(Path(args.save).read_text()), **answers}
        Path(args.save).write_text(json.dumps(answers, indent=0, sort_keys=True))
        errors = [n for n, a in answers.items() if "error" in a]
        print(f"{len(answers)} cases saved to {args.save} in {time.monotonic() - t_all:.0f} s"
              + (f"; {len(errors)} raised: {errors}" if errors else ""))
        return 1 if errors else 0
    print(f"{len(names) - len(failed)} of {len(names)} cases bit-identical, {total_diffs} differences"
          + (f" (and {intended_diffs} intended: {args.intended})" if intended_diffs else "")
          + f" ({time.monotonic() - t_all:.0f} s)" + (f"; differ: {failed}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
