"""``robustness inspect | plot | recover``: command-line access to MCAP run logs.

The CLI owner wires these in with ``add_log_commands(subparsers)``; every handler is
``func(args) -> int`` (0 success, 2 bad input with a one-line error on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import yaml

from ..core.logs.files import LogSetupError
from ..core.logs.reader import LogReadError, open_log
from ..core.logs.recover import recover_log
from ..core.minrad.wording import lower_end, upper_end


def _fail(command: str, message: str) -> int:
    print(f"robustness {command}: error: {message}", file=sys.stderr)
    return 2


def add_log_commands(subparsers) -> None:
    """Register ``inspect``, ``plot`` and ``recover`` on an argparse subparsers object."""
    p = subparsers.add_parser("inspect", help="summarise an MCAP run log (or an optimisation log directory)",
                              description="Summarise a run log: experiment, seed, parameters, trials and "
                                          "their outcomes, the radius history.")
    p.add_argument("log", help="a .mcap run log, or an optimisation log directory with index.yaml")
    p.add_argument("--trials", action="store_true", help="also list every trial")
    p.set_defaults(func=cmd_inspect)

    p = subparsers.add_parser("plot", help="plot one trial's trajectory from a run log",
                              description="Plot each coordinate of one logged trial over time (one small "
                                          "panel per coordinate, the base pose too when logged).")
    p.add_argument("log", help="a .mcap run log")
    p.add_argument("--trial", type=int, required=True, metavar="K", help="trial id (see `robustness inspect --trials`)")
    p.add_argument("--out", metavar="PNG", help="output image (default: <log>-trial<K>.png next to the log)")
    p.add_argument("--velocity", action="store_true", help="plot velocities instead of positions")
    p.add_argument("--robot", action="store_true", help="draw the robot at a few instants from its logged link "
                   "frames (/tf) instead")
    p.set_defaults(func=cmd_plot)

    p = subparsers.add_parser("recover", help="rebuild a truncated run log (e.g. after a crash)",
                              description="Rebuild a complete MCAP file from the complete chunks of a truncated "
                                          "one, so standard readers open it.")
    p.add_argument("log", help="the truncated .mcap file")
    p.add_argument("--out", metavar="FIXED", help="output file (default: <log>.recovered.mcap; the input is kept)")
    p.set_defaults(func=cmd_recover)


# ---------------------------------------------------------------------------
# inspect


def _fmt(value: float) -> str:
    return "nan" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.4g}"


def _inspect_directory(path: Path) -> int:
    index = path / "index.yaml"
    try:
        doc = yaml.safe_load(index.read_text())
    except (OSError, yaml.YAMLError) as exc:
        return _fail("inspect", f"{index}: cannot read the optimisation index: {exc}")
    if not isinstance(doc, dict) or not isinstance(doc.get("candidates"), list):
        return _fail("inspect", f"{index}: not an optimisation log index (no candidates list)")
    cands = doc["candidates"]
    print(f"optimisation log: {path}")
    print(f"experiment: {doc.get('experiment', '')}   seed: {doc.get('seed', '')}   log mode: {doc.get('log_mode', '')}")
    print(f"candidates: {len(cands)}")
    print(f"  {'#':>4} {'gen':>4} {'radius':>8}  parameters  file")
    best = None
    for c in cands:
        params = ", ".join(f"{k}={v:.4g}" for k, v in (c.get("parameters") or {}).items())
        radius = c.get("radius")
        print(f"  {c.get('candidate', ''):>4} {c.get('generation', ''):>4} {_fmt(radius):>8}  {params}  {c.get('file', '')}")
        if radius is not None and (best is None or radius > best.get("radius")):
            best = c
    if best is not None:
        print(f"best: candidate {best['candidate']} with R* = {_fmt(best['radius'])}")
    return 0


def _units(info) -> tuple[dict[str, str], dict[str, str]]:
    """The units of a run's disturbance dimensions and design parameters, by name, from the
    resolved experiment the log holds (empty when it has none)."""
    try:
        doc = yaml.safe_load(info.experiment_yaml or "") or {}
    except yaml.YAMLError:
        return {}, {}

    def units(key):
        items = doc.get(key) if isinstance(doc, dict) else None
        return {str(d["name"]): str(d.get("unit") or "") for d in items or [] if isinstance(d, dict) and "name" in d}

    return units("disturbances"), units("parameters")


def _with_unit(name: str, value: float, units: dict[str, str], digits: str = ".4g") -> str:
    unit = units.get(name, "")
    return f"{name}={value:{digits}}" + (f" {unit}" if unit else "")


def _ending(log) -> str:
    """How the run ended: finished, cancelled (its /summary says so), or not at all (no /summary)."""
    if log.result is None:
        return ("did not finish: no /summary (the process was killed or the run failed); "
                "every trial up to the end is here")
    if log.result.get("cancelled"):
        return "cancelled (a client's cancel or a stopping node ended it early): the bracket is partial"
    return "finished"


def cmd_inspect(args) -> int:
    path = Path(args.log)
    if path.is_dir() and (path / "index.yaml").is_file():
        return _inspect_directory(path)
    try:
        with open_log(path) as log:
            info = log.run_info
            size = path.stat().st_size
            print(f"log: {path} ({size / 1024:.1f} KiB, profile {log.header.profile or '?'}, "
                  f"written by robustness_ros {info.package_version or '?'})")
            print(f"experiment: {info.experiment or '?'}   seed: {info.seed}")
            if info.command:
                print(f"command: {info.command}")
            print(f"run: {_ending(log)}")
            dimension_units, parameter_units = _units(info)
            params = ", ".join(_with_unit(k, v, parameter_units, ".6g") for k, v in info.parameters.items())
            print(f"parameters: {params or '(defaults)'}")
            print(f"log mode: {log.mode or '?'}   decimation: {log.decimation}")
            steps = log.trajectory_steps()
            with_traj = sum(1 for n in steps.values() if n)
            n_rec = sum(t.recovered for t in log.trials)
            print(f"trials: {len(log.trials)} ({n_rec} recovered, {len(log.trials) - n_rec} failed)   "
                  f"trajectories: {with_traj} ({sum(steps.values())} steps)")
            uncounted = sum(not t.counted for t in log.trials)
            if uncounted:
                print(f"not counted: {uncounted} of the trials ran past the failure that decided their batch "
                      "(or ahead of need, never asked for); they are in no count or radius")
            outcomes = log.outcomes_by_reason()
            if outcomes:
                print("outcomes: " + ", ".join(f"{k} {v}" for k, v in outcomes.most_common()))
            if log.iterations:
                print("iterations:")
                print(f"  {'it':>3} {'radius':>8} {'bracket':>20} {'samples':>9} {'failures':>8}")
                for it in log.iterations:
                    bracket = f"[{_fmt(it.radius_lower)}, {_fmt(it.radius_upper)}]"
                    print(f"  {it.iteration:>3} {_fmt(it.radius):>8} {bracket:>20} "
                          f"{f'{it.samples_done}/{it.samples_total}':>9} {it.failures:>8}")
            if log.result is not None:  # the run's own result (logs of finished runs)
                r = log.result
                bound = r["failure_fraction_bound"] if r["lower_samples"] else None
                print("upper end: " + upper_end(r["radius_upper"], r["certified"], r["dimension_names"],
                                                r["closest_failure"], r["critical_direction"],
                                                [dimension_units.get(n, "") for n in r["dimension_names"]]))
                ball = r.get("ball_samples", 0)
                print("lower end: " + lower_end(r["radius_lower"], r["lower_samples"], bound, r["confidence"],
                                                r.get("ball_radius", 0.0), ball,
                                                r.get("ball_failure_fraction_bound") if ball else None))
            elif log.iterations:  # an interrupted run: where its ends were after the last iteration
                last = log.iterations[-1]
                print(f"after the last iteration: closest failure at |u| = {_fmt(last.radius_upper)}, "
                      f"statistical lower end {_fmt(last.radius_lower)} (the run did not finish)")
            if args.trials:
                print("trials:")
                print(f"  {'id':>5} {'it':>3} {'radius':>8} {'outcome':>14} {'counted':>7} {'sim s':>7} {'steps':>6}"
                      "  disturbance")
                for t in log.trials:
                    dist = ", ".join(_with_unit(n, v, dimension_units) for n, v in zip(t.names, t.physical, strict=False))
                    print(f"  {t.trial_id:>5} {t.iteration:>3} {_fmt(t.radius):>8} {t.outcome:>14} "
                          f"{'yes' if t.counted else 'no':>7} {t.sim_duration:>7.3f} {steps.get(t.trial_id, 0):>6}  {dist}")
    except LogReadError as exc:
        return _fail("inspect", str(exc))
    except OSError as exc:
        return _fail("inspect", f"{path}: {exc.strerror or exc}")
    return 0


# ---------------------------------------------------------------------------
# plot


def _euler(q):
    """(N, 4) quaternions (x, y, z, w) -> (N, 3) roll, pitch, yaw in rad."""
    import numpy as np

    q = q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-12)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def plot_trial(log, trial_id: int, out: Path, velocity: bool = False) -> Path:
    """Draw one trial's coordinates over time, one small panel each; returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    info = log.trial(trial_id)
    traj = log.trajectory(trial_id)
    series = [(name, traj.velocity[:, i] if velocity else traj.position[:, i], "rad/s or m/s" if velocity else "")
              for i, name in enumerate(traj.names)]
    if traj.base_pose is not None:
        labels = ("base x [m]", "base y [m]", "base z [m]")
        series += [(label, traj.base_pose[:, i], "") for i, label in enumerate(labels)]
        rpy = _euler(traj.base_pose[:, 3:7])
        series += [(label, rpy[:, i], "") for i, label in enumerate(("base roll [rad]", "base pitch [rad]",
                                                                       "base yaw [rad]"))]
    ncols = 3 if len(series) > 4 else max(1, len(series))
    nrows = math.ceil(len(series) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(3.6 * ncols, 7.2), 1.9 * nrows + 1.0), sharex=True, squeeze=False)
    for ax, (name, values, _unit) in zip(axes.flat, series, strict=False):
        ax.plot(traj.t, values, lw=1.0)
        ax.set_title(name, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(series):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t since disturbance [s]", fontsize=8)
    dist = ", ".join(f"{n}={v:.3g}" for n, v in zip(info.names, info.physical, strict=False))
    what = "velocity" if velocity else "position"
    fig.suptitle(f"{log.run_info.experiment} trial {info.trial_id} ({what}): {info.outcome} "
                 f"after {info.sim_duration:.2f} s\nradius {info.radius:.3g}; {dist}", fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_robot_trial(log, trial_id: int, out: Path) -> Path:
    """Draw the robot of one trial from the log's link frames (:mod:`...core.analysis.robot_view`)."""
    from ..core.analysis.robot_view import plot_robot

    info = log.trial(trial_id)
    traj = log.trajectory(trial_id)
    if traj.link_transforms is None:
        raise LogReadError(f"{log.path}: trial {trial_id} has no link frames (/tf): only the pybullet robots "
                           "log them, in logs written since format 2")
    dist = ", ".join(f"{n}={v:.3g}" for n, v in zip(info.names, info.physical, strict=False))
    return plot_robot(traj, out, title=f"{log.run_info.experiment} trial {info.trial_id}: {dist}; {info.outcome} "
                                       f"after {info.sim_duration:.2f} s (from the log's /tf)")


def cmd_plot(args) -> int:
    path = Path(args.log)
    out = Path(args.out) if args.out else path.with_name(f"{path.stem}-trial{args.trial}.png")
    try:
        with open_log(path) as log:
            if args.robot:
                plot_robot_trial(log, args.trial, out)
            else:
                plot_trial(log, args.trial, out, velocity=args.velocity)
    except LogReadError as exc:
        return _fail("plot", str(exc))
    except OSError as exc:
        return _fail("plot", f"{out}: cannot write the plot: {exc.strerror or exc}")
    print(out)
    return 0


# ---------------------------------------------------------------------------
# recover


def cmd_recover(args) -> int:
    try:
        report = recover_log(args.log, args.out)
    except (LogReadError, LogSetupError) as exc:
        return _fail("recover", str(exc))
    state = "was complete, rewritten" if report.was_complete else f"dropped a torn tail of {report.dropped_bytes} bytes"
    try:
        with open_log(report.path) as log:
            trials = f", {len(log.trials)} complete trials"
    except LogReadError:
        trials = " (not a robustness_ros run log, but a valid MCAP file now)"
    print(f"{report.path}: {report.messages} messages from {report.chunks} chunks{trials}; input {state}")
    return 0


def main(argv=None) -> int:  # pragma: no cover - the real entry point is robustness_ros.cli
    parser = argparse.ArgumentParser(prog="robustness")
    add_log_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
