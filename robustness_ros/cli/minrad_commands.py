"""``robustness experiments | new-experiment | minrad | grid``: listing and starting experiments,
estimating R*.

    robustness experiments [--json]
    robustness new-experiment --urdf PATH [--name NAME] [--engine pybullet|mujoco] [--output FILE]
    robustness minrad EXPERIMENT [--samples N] [--iterations N] [--max-radius R] [--strategy S]
                                 [--workers N] [--seed S] [--set key=value ...] [--param name=value ...] [--json]
                                 [--backend serial|process|ray [--ray-address ADDR]]
    robustness grid EXPERIMENT --resolution N [--plot out.png] [--workers N] [--json]

Thin over :class:`~robustness_ros.core.minrad.run.MinRadRun` (validation, the MCAP log) and
:func:`~robustness_ros.core.analysis.brute_force.grid_map`; registered by
:func:`add_minrad_commands`.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys

from ..core.analysis.brute_force import grid_map
from ..core.evaluation import ExperimentSystemFactory, make_pool, open_pool
from ..core.minrad.result import MinRadResult
from ..core.minrad.run import MinRadRun
from ..core.minrad.wording import result_lines
from ..core.model.experiment import ExperimentError, available_experiments, load_experiment
from ..core.model.minrad_settings import LOG_MODES, SETTINGS
from ..core.systems.registry import check_system
from .common import (
    UsageError,
    add_command,
    experiment_args,
    load_experiment_arg,
    parameter_values,
    progress,
    stdout_to_stderr,
)
from .sigterm import exit_if_terminating, terminating


def _pool(args, experiment):
    """The pool --backend/--ray-address/--workers ask for (default: serial for 1 worker, else processes)."""
    workers = args.workers or experiment.minrad.workers
    if args.ray_address and args.backend != "ray":
        raise UsageError("--ray-address: only with --backend ray")
    if args.backend is None:
        return make_pool(workers)
    return open_pool(args.backend, workers, address=args.ray_address)


def _run_minrad(args, experiment, pool, params, log_mode: str | None = None) -> MinRadResult:
    """minRad with a progress bar; logged to MCAP as ``log_mode`` (None: the experiment's) says."""
    run = MinRadRun.from_request(
        experiment, params, **{name: getattr(args, name) for name in RUN_FLAGS}, log_mode=log_mode,
        log_directory=args.log_dir, command=" ".join(["robustness", *sys.argv[1:]]))
    with progress(None, f"minRad {experiment.name}", args.quiet) as bar:
        def on_iteration(rec):
            bar.set_postfix_str(f"{rec.phase} R_hi {rec.radius_upper:.4g} R_lo {rec.radius_lower:.4g}", refresh=False)

        result = run.execute(pool, on_trial=lambda rec: bar.update(1), on_iteration=on_iteration,
                             should_stop=terminating)
    exit_if_terminating()  # stopped by SIGTERM: the log is closed, no partial result printed
    return result


def summary(result: MinRadResult, experiment) -> str:
    """A human-readable account of a minRad result."""
    upper, lower = result_lines(result, [d.unit for d in experiment.space.dimensions])
    phases = ", ".join(f"{k} {v}" for k, v in result.phase_simulations.items())
    lines = [
        f"experiment      {experiment.name} (strategy {result.strategy}, seed {result.seed}, normalised units, "
        f"resolution {result.resolution:.3g})",
        f"upper end       {upper}",
        f"lower end       {lower}",
        f"simulations     {result.simulations} counted, {result.simulations_total} run" + (f" ({phases})" if phases else ""),
        "p(r)            " + "  ".join(f"{r.radius:.4g}: {r.failures}/{r.samples} [{r.p_low:.2g}, {r.p_high:.2g}]"
                                       for r in sorted(result.profile, key=lambda r: r.radius)),
    ]
    if result.strategy != "critical":
        lines.append("history         " + " ".join(
            f"{h.radius:.4g}{'+' if h.all_recovered else '-'}" for h in result.history))
    lines += [f"warning         {w}" for w in result.warnings]
    if result.log_path:
        lines.append(f"log             {result.log_path}")
    if result.cancelled:
        lines.append("cancelled       the result is partial")
    return "\n".join(lines)


def cmd_experiments(args) -> int:
    """List the experiments found in the config directories."""
    found = available_experiments()
    if args.json:
        print(json.dumps({name: str(path) for name, path in found.items()}, indent=2))
        return 0
    width = max((len(n) for n in found), default=0)
    for name, path in sorted(found.items()):
        try:
            exp = load_experiment(path)
            check_system(exp)
            description = exp.description
        except ExperimentError as exc:
            description = f"(invalid: {exc})"
        print(f"{name:<{width}}  {' '.join(description.split())}")
    return 0


def cmd_minrad(args) -> int:
    """Estimate R* of an experiment (logged to MCAP unless --log-mode off)."""
    experiment = load_experiment_arg(args)
    params = experiment.design(parameter_values(args))
    with stdout_to_stderr(), _pool(args, experiment) as pool:
        result = _run_minrad(args, experiment, pool, params, args.log_mode)
    if args.json:
        print(json.dumps({"experiment": experiment.name, "parameters": params, **result.to_dict(),
                          "plot": args.plot}, indent=2))
    else:
        print(summary(result, experiment))
    if args.plot:
        from ..core.analysis.plots import plot_profile

        rows = result.profile
        plot_profile([r.radius for r in rows], [r.samples for r in rows], [r.failures for r in rows],
                     [r.p_low for r in rows], [r.p_high for r in rows], result.radius,
                     result.radius_upper if result.certified else None, args.plot,
                     title=f"{experiment.name}: failing fraction per sphere ({result.strategy}, seed {result.seed})")
        if not args.json:
            print(f"plot            {args.plot}")
    return 0


def cmd_grid(args) -> int:
    """Brute-force recover/fail map over a 2-D D, with the minRad bracket over it."""
    experiment = load_experiment_arg(args)
    params = experiment.design(parameter_values(args))
    if experiment.space.dim != 2:
        raise UsageError(f"disturbances: grid needs a 2-D disturbance space, {experiment.name} has "
                         f"{experiment.space.dim} ({', '.join(experiment.space.names)})")
    factory = ExperimentSystemFactory.from_experiment(experiment)
    with stdout_to_stderr(), _pool(args, experiment) as pool:
        evaluate = functools.partial(pool.evaluate, factory, parameters=params)
        with progress(args.resolution ** 2, f"grid {experiment.name}", args.quiet) as bar:
            grid = grid_map(evaluate, experiment.space, args.resolution, on_progress=bar.update,
                            should_stop=terminating)
        exit_if_terminating()
        result = None if args.no_minrad else _run_minrad(args, experiment, pool, params, args.log_mode or "off")
    if args.plot:
        from ..core.analysis.plots import plot_grid

        plot_grid(grid, args.plot, result, title=f"{experiment.name}: {args.resolution}x{args.resolution} grid")
    if args.json:
        out = {"experiment": experiment.name, "parameters": params, "grid": grid.to_dict(),
               "minrad": None if result is None else result.to_dict(), "plot": args.plot}
        print(json.dumps(out, indent=2))
    else:
        n_fail = int((~grid.recovered).sum())
        cf = grid.closest_failure_norm
        print(f"grid            {args.resolution}x{args.resolution} nodes, {n_fail} fail; closest failing node "
              f"|u| = {'none' if cf is None else f'{cf:.4g}'}")
        if result is not None:
            print(summary(result, experiment))
        if args.plot:
            print(f"plot            {args.plot}")
    return 0


def cmd_new_experiment(args) -> int:
    """Write a starting legged-robot experiment for a URDF (to ``--output`` or stdout)."""
    from pathlib import Path

    from ..core.systems.legged.template import experiment_template
    from ..core.systems.urdf import resolve_urdf

    try:
        path = resolve_urdf(args.urdf)
    except FileNotFoundError as exc:
        raise UsageError(f"--urdf: {exc}") from None
    name = args.name or Path(args.urdf).stem
    text = experiment_template(args.urdf, path, name, args.engine)
    if args.output:
        Path(args.output).write_text(text)
        print(f"wrote {args.output}: check the GUESS lines, then `robustness minrad {args.output}`", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


# the settings a minRad command takes as flags (the settings table's, but workers: experiment_args has it)
RUN_FLAGS = [name for name in SETTINGS if name not in ("workers", "log_mode")]


def _minrad_args(p: argparse.ArgumentParser) -> None:
    """The settings table's flags (``--samples`` ...), their help its docs."""
    for name in RUN_FLAGS:
        row = SETTINGS[name]
        p.add_argument(row.flag, type=row.kind, help=row.help())
    row = SETTINGS["log_mode"]
    p.add_argument(row.flag, choices=LOG_MODES, help=f"{row.help()}; grid: off unless given")
    p.add_argument("--log-dir", metavar="DIR", help="where logs go (default: the experiment's log.directory)")


def _backend_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=("serial", "process", "ray"),
                   help="evaluation pool (default: serial for 1 worker, else process)")
    p.add_argument("--ray-address", metavar="ADDR",
                   help="with --backend ray: join this cluster (the head's host:port, or auto); default local")


def add_minrad_commands(subparsers) -> None:
    """Register ``experiments``, ``new-experiment``, ``minrad`` and ``grid``."""
    p = add_command(subparsers, "experiments", cmd_experiments, "list the experiments (name and description)")
    p.add_argument("--json", action="store_true", help="print name -> file as JSON")
    p = add_command(subparsers, "new-experiment", cmd_new_experiment,
                    "write a starting legged-robot experiment file from a URDF")
    p.add_argument("--urdf", required=True, help="the robot: a file, package://pkg/path.urdf or a pybullet_data path")
    p.add_argument("--name", help="experiment name (default: the URDF's file name)")
    p.add_argument("--engine", choices=("pybullet", "mujoco"), default="pybullet", help="physics engine")
    p.add_argument("--output", "-o", metavar="FILE", help="where to write it (default: stdout)")
    p = add_command(subparsers, "minrad", cmd_minrad, "estimate the minimal radius R* of an experiment")
    experiment_args(p)
    _minrad_args(p)
    p.add_argument("--plot", metavar="PNG", help="save p(r), the failing fraction per sampled sphere, with both ends")
    _backend_args(p)
    p = add_command(subparsers, "grid", cmd_grid, "brute-force recover/fail map over a 2-D disturbance space")
    experiment_args(p)
    _minrad_args(p)
    p.add_argument("--resolution", type=int, required=True, help="nodes per dimension")
    p.add_argument("--plot", metavar="PNG", help="save the map with minRad's two ends drawn over it")
    p.add_argument("--no-minrad", action="store_true", help="only the grid, no minRad run")
    _backend_args(p)
