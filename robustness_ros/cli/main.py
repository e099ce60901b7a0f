"""``robustness``: the command line over the core (no ROS needed).

    robustness experiments
    robustness minrad EXPERIMENT [--samples N] [--iterations N] [--max-radius R] [--strategy S]
                                 [--workers N] [--seed S] [--set key=value ...] [--param name=value ...] [--json]
                                 [--backend serial|process|ray [--ray-address ADDR]]
    robustness grid EXPERIMENT --resolution N [--plot out.png] [--workers N] [--json]

Each subcommand is one function; :func:`build_parser` returns the parser so other modules
can add subcommands (``subparsers = parser._subparsers_action``, or call
:func:`add_command`). Bad input (an unknown experiment, an invalid field, a parameter out of
bounds) prints one line naming what is wrong and exits with status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import sys
from collections.abc import Callable

from ..core.analysis.brute_force import grid_map
from ..core.evaluation import ExperimentSystemFactory, PoolError, make_pool, open_pool
from ..core.minrad.result import MinRadResult
from ..core.minrad.run import MinRadRun
from ..core.minrad.settings import RequestError
from ..core.minrad.strategies import STRATEGIES
from ..core.model.experiment import LOG_MODES, ExperimentError, available_experiments, load_experiment
from ..core.model.spaces import SpaceError
from .sigterm import exit_on_sigterm

USAGE_ERRORS = (ExperimentError, SpaceError, RequestError)
ROS_COMMANDS = frozenset({"replay", "send", "echo"})  # rclpy handles their signals (see .sigterm)


class UsageError(ValueError):
    """A bad command-line value (exit status 2)."""


def key_values(items: list[str] | None, flag: str) -> dict[str, str]:
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UsageError(f"{flag} {item!r}: expected key=value")
        out[key.strip()] = value.strip()
    return out


def parameter_values(args) -> dict[str, float]:
    params = {}
    for name, value in key_values(args.param, "--param").items():
        try:
            params[name] = float(value)
        except ValueError:
            raise UsageError(f"--param {name}={value!r}: expected a number") from None
    return params


def _load(args):
    return load_experiment(args.experiment, key_values(args.set, "--set"))


def _pool(args, experiment):
    """The pool --backend/--ray-address/--workers ask for (default: serial for 1 worker, else processes)."""
    workers = args.workers or experiment.minrad.workers
    if args.ray_address and args.backend != "ray":
        raise UsageError("--ray-address: only with --backend ray")
    if args.backend is None:
        return make_pool(workers)
    return open_pool(args.backend, workers, address=args.ray_address)


def _progress(total: int | None, desc: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, disable=True if quiet else None, leave=False,
                unit="sim", dynamic_ncols=True)


@contextlib.contextmanager
def stdout_to_stderr():
    """Keep stdout for the result: simulators that print from C (pybullet's ``argv[0]=``)
    write to file descriptor 1, in this process and in the workers it spawns."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no real stdout (embedded use): nothing to protect
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _run_minrad(args, experiment, pool, params) -> MinRadResult:
    """minRad with a progress bar; logged to MCAP as ``--log-mode``/the experiment says."""
    run = MinRadRun.from_request(
        experiment, params, samples=args.samples, iterations=args.iterations, max_radius=args.max_radius,
        strategy=args.strategy, seed=args.seed, log_mode=getattr(args, "log_mode", None) or "off",
        log_directory=getattr(args, "log_dir", None), command=" ".join(["robustness", *sys.argv[1:]]))
    iterations = run.settings.iterations
    with _progress(None, f"minRad {experiment.name}", args.quiet) as bar:
        def on_iteration(rec):
            bar.set_postfix_str(f"it {rec.iteration + 1}/{iterations} R in [{rec.radius_lower:.4g}, "
                                f"{rec.radius_upper:.4g}]", refresh=False)

        return run.execute(pool, on_trial=lambda rec: bar.update(1), on_iteration=on_iteration)


def summary(result: MinRadResult, experiment) -> str:
    """A human-readable account of a minRad result."""
    lines = [
        f"experiment      {experiment.name}",
        f"R*              in [{result.radius:.6g}, {result.radius_upper:.6g}] (normalised; resolution "
        f"{result.resolution:.3g}, strategy {result.strategy}, seed {result.seed})",
        f"simulations     {result.simulations} counted, {result.simulations_total} run",
    ]
    if result.failure_fraction_bound is not None:
        lines.append(f"confidence      failing fraction at R = {result.radius:.6g} is below "
                     f"{result.failure_fraction_bound:.3g} with {result.confidence:.0%} confidence")
    if result.closest_failure is not None:
        parts = ", ".join(f"{d.name} = {v:.4g}{(' ' + d.unit) if d.unit else ''}"
                          for d, v in zip(experiment.space.dimensions, result.closest_failure, strict=True))
        lines.append(f"closest failure {parts} (|u| = {result.closest_failure_norm:.4g})")
    lines.append("history         " + " ".join(
        f"{h.radius:.4g}{'+' if h.all_recovered else '-'}" for h in result.history))
    lines += [f"warning         {w}" for w in result.warnings]
    if result.log_path:
        lines.append(f"log             {result.log_path}")
    if result.cancelled:
        lines.append("cancelled       the result is partial")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# subcommands


def cmd_experiments(args) -> int:
    """List the experiments found in the config directories."""
    found = available_experiments()
    if args.json:
        print(json.dumps({name: str(path) for name, path in found.items()}, indent=2))
        return 0
    width = max((len(n) for n in found), default=0)
    for name, path in sorted(found.items()):
        try:
            description = load_experiment(path).description
        except ExperimentError as exc:
            description = f"(invalid: {exc})"
        print(f"{name:<{width}}  {' '.join(description.split())}")
    return 0


def cmd_minrad(args) -> int:
    """Estimate R* of an experiment (logged to MCAP unless --log-mode off)."""
    experiment = _load(args)
    params = experiment.parameters.resolve(parameter_values(args))
    args.log_mode = args.log_mode or experiment.log.mode
    with stdout_to_stderr(), _pool(args, experiment) as pool:
        result = _run_minrad(args, experiment, pool, params)
    if args.json:
        print(json.dumps({"experiment": experiment.name, "parameters": params, **result.to_dict()}, indent=2))
    else:
        print(summary(result, experiment))
    return 0


def cmd_grid(args) -> int:
    """Brute-force recover/fail map over a 2-D D, with the minRad bracket over it."""
    experiment = _load(args)
    params = experiment.parameters.resolve(parameter_values(args))
    if experiment.space.dim != 2:
        raise UsageError(f"disturbances: grid needs a 2-D disturbance space, {experiment.name} has "
                         f"{experiment.space.dim} ({', '.join(experiment.space.names)})")
    factory = ExperimentSystemFactory.from_experiment(experiment)
    with stdout_to_stderr(), _pool(args, experiment) as pool:
        evaluate = functools.partial(pool.evaluate, factory, parameters=params)
        with _progress(args.resolution ** 2, f"grid {experiment.name}", args.quiet) as bar:
            grid = grid_map(evaluate, experiment.space, args.resolution, on_result=lambda i, r: bar.update(1))
        result = None if args.no_minrad else _run_minrad(args, experiment, pool, params)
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


def cmd_replay(args) -> int:
    """Run the replay node on a log (needs the ROS 2 environment)."""
    if not args.rate > 0:
        raise UsageError(f"--rate: must be > 0, got {args.rate}")
    from ..core.logs.reader import open_log

    with open_log(args.log) as log:  # a missing or broken log is a usage error, before ROS starts
        if args.trial >= 0:
            log.trial(args.trial)
    from ..nodes.replay_node import main as replay_main

    return replay_main(["replay", "--ros-args", "-p", f"log:={args.log}", "-p", f"trial:={args.trial}",
                        "-p", f"rate:={float(args.rate)}", "-p", f"loop:={'true' if args.loop else 'false'}"])


# ---------------------------------------------------------------------------
# parser


def experiment_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("experiment", help="experiment name (see `robustness experiments`) or path to a YAML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override an experiment field by dotted path, e.g. minrad.samples=32 (repeatable)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="design parameter value in physical units (repeatable)")
    p.add_argument("--workers", type=int, help="worker processes (default: the experiment's minrad.workers)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _minrad_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--samples", type=int, help="samples per radius n_s")
    p.add_argument("--iterations", type=int, help="bisection iterations n_i")
    p.add_argument("--max-radius", type=float, help="R_max, normalised")
    p.add_argument("--strategy", help=f"one of {', '.join(STRATEGIES)}")
    p.add_argument("--seed", type=int, help="random seed (>= 0)")
    p.add_argument("--log-mode", choices=LOG_MODES,
                   help="MCAP log: off, trials (records only), failures (+ failed trajectories), all "
                        "(default: the experiment's log.mode for minrad, off for grid)")
    p.add_argument("--log-dir", metavar="DIR", help="where logs go (default: the experiment's log.directory)")


def _backend_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=("serial", "process", "ray"),
                   help="evaluation pool (default: serial for 1 worker, else process)")
    p.add_argument("--ray-address", metavar="ADDR",
                   help="with --backend ray: join this cluster (the head's host:port, or auto); default local")


def add_command(subparsers, name: str, func: Callable, help: str) -> argparse.ArgumentParser:
    """Add a subcommand whose ``func(args) -> exit status`` runs it."""
    p = subparsers.add_parser(name, help=help, description=help)
    p.set_defaults(func=func)
    return p


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="robustness", description="Robustness (minimal radius R*) of simulated "
                                     "systems to disturbances.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser._subparsers_action = sub
    p = add_command(sub, "experiments", cmd_experiments, "list the experiments (name and description)")
    p.add_argument("--json", action="store_true", help="print name -> file as JSON")
    p = add_command(sub, "minrad", cmd_minrad, "estimate the minimal radius R* of an experiment")
    experiment_args(p)
    _minrad_args(p)
    _backend_args(p)
    p = add_command(sub, "grid", cmd_grid, "brute-force recover/fail map over a 2-D disturbance space")
    experiment_args(p)
    _minrad_args(p)
    p.add_argument("--resolution", type=int, required=True, help="nodes per dimension")
    p.add_argument("--plot", metavar="PNG", help="save the map with the minRad bracket drawn over it")
    p.add_argument("--no-minrad", action="store_true", help="only the grid, no minRad run")
    _backend_args(p)
    from .optimize_commands import add_optimize_commands  # optimize, variance (design optimisation)
    add_optimize_commands(sub)
    from .log_commands import add_log_commands  # inspect, plot, recover (MCAP logs)
    add_log_commands(sub)
    from .ros_commands import add_ros_commands  # send, echo (to running nodes over DDS)
    add_ros_commands(sub)
    p = add_command(sub, "replay", cmd_replay, "republish logged trials on joint_states over ROS 2 (replay_node)")
    p.add_argument("log", help="MCAP log of a run")
    p.add_argument("--trial", type=int, default=-1, help="trial id (default: every trial with a trajectory)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed (default: recorded timing)")
    p.add_argument("--loop", action="store_true", help="start again at the end")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; SIGTERM unwinds it like Ctrl-C so its logs are finalised (exit 143)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with contextlib.nullcontext() if args.command in ROS_COMMANDS else exit_on_sigterm():
            return args.func(args)
    except (UsageError, *USAGE_ERRORS, ValueError) as exc:
        print(f"robustness {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except PoolError as exc:  # e.g. a Ray cluster that cannot be joined or has no free CPUs
        print(f"robustness {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"robustness {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
