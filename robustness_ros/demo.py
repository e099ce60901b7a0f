"""The main job: a real MinRad goal over DDS on the default experiment.

Starts ``minrad_server`` as its own process, sends a ``MinRad`` goal from a client node,
prints feedback as it arrives and the result, draws the bisection history to a PNG, then
stops the server with SIGINT and checks that it exited cleanly. For a 2-D disturbance space
it also simulates a brute-force grid (core, same worker count) and draws the recover/fail
map with the minRad bracket over it, the check that the estimate is right.

    ./run.sh demo [--experiment NAME] [--workers N] [--samples N] [--iterations N] [--grid N] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

DEFAULT_EXPERIMENT = "laikago_push"


def _parse(argv):
    p = argparse.ArgumentParser(prog="robustness demo", description=__doc__.split("\n\n")[0])
    p.add_argument("--experiment", default=DEFAULT_EXPERIMENT, help="experiment to run (default: %(default)s)")
    p.add_argument("--workers", type=int, default=2, help="simulator worker processes (default: %(default)s)")
    p.add_argument("--samples", type=int, default=-1, help="samples per radius (default: the experiment's)")
    p.add_argument("--iterations", type=int, default=-1, help="bisection iterations (default: the experiment's)")
    p.add_argument("--seed", type=int, default=-1, help="random seed (default: the experiment's)")
    p.add_argument("--out", default="out", help="directory for the PNG and the log (default: %(default)s)")
    p.add_argument("--grid", type=int, default=11, help="brute-force map nodes per dimension, 0 = none "
                   "(default: %(default)s)")
    p.add_argument("--timeout", type=float, default=900.0, help="give up after this many seconds")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)

    from robustness_interfaces.action import MinRad

    from .cli.ros_commands import feedback_line, result_lines
    from .core.model.experiment import load_experiment
    from .nodes.client import send_minrad_goal

    server = subprocess.Popen(  # its log goes to stderr; stdout only has pybullet's banner
        [sys.executable, "-m", "robustness_ros.nodes.minrad_server", "--ros-args",
         "-p", f"workers:={args.workers}", "-p", f"log_directory:={out / 'logs'}"],
        stdout=subprocess.DEVNULL,
    )
    print(f"[demo] started minrad_server (pid {server.pid}, {args.workers} workers, "
          f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, discovery {os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']})")
    status = 1
    try:
        goal = MinRad.Goal(experiment=args.experiment, samples=args.samples, iterations=args.iterations,
                           seed=args.seed, log_mode="all")
        last = [None]

        def on_feedback(fb):
            key = (fb.iteration, fb.samples_done, fb.radius_lower, fb.radius_upper)
            if key != last[0]:
                last[0] = key
                print(feedback_line(fb), flush=True)

        print("[demo] sending a MinRad goal over DDS")
        t0 = time.monotonic()
        try:
            result = send_minrad_goal(goal, on_feedback, timeout=args.timeout)
        except (TimeoutError, RuntimeError) as exc:
            print(f"[demo] {exc}", file=sys.stderr)
            return 1
        elapsed = time.monotonic() - t0
        if not result.success:
            print(f"[demo] MinRad failed: {result.message}", file=sys.stderr)
            return 1
        units = [d.unit for d in load_experiment(args.experiment).space.dimensions]
        print("\n".join(result_lines(args.experiment, result, units)))
        print(f"[demo] the goal took {elapsed:.1f} s")
        png = out / f"{args.experiment}_profile.png"
        _plot_profile(result, png, args.experiment)
        print(f"[demo] failing-fraction profile p(r): {png}")
        if args.grid:
            _grid_map(args, result, out)
        status = 0
    finally:
        status = _stop(server, status)
    return status


def _plot_profile(result, path: Path, experiment: str) -> None:
    from .core.analysis.plots import plot_profile

    plot_profile(result.profile_radius, result.profile_samples, result.profile_failures, result.profile_low,
                 result.profile_high, result.radius_lower, result.radius_upper if result.certified else None, path,
                 title=f"{experiment}: failing fraction per sphere (MinRad goal)")


def _grid_map(args, result, out: Path) -> None:
    """Brute-force map of a 2-D D with the goal's bracket over it (core calls, no ROS)."""
    import functools
    from types import SimpleNamespace

    import numpy as np

    from .core.analysis.brute_force import grid_map
    from .core.analysis.plots import plot_grid
    from .core.evaluation import ExperimentSystemFactory, make_pool
    from .core.model.experiment import load_experiment

    experiment = load_experiment(args.experiment)
    if experiment.space.dim != 2:
        return
    t0 = time.monotonic()
    factory = ExperimentSystemFactory.from_experiment(experiment)
    from .cli.common import stdout_to_stderr

    with stdout_to_stderr(), make_pool(args.workers) as pool:  # keep pybullet's banner out of the output
        evaluate = functools.partial(pool.evaluate, factory, parameters=experiment.parameters.defaults())
        grid = grid_map(evaluate, experiment.space, args.grid)
    closest = np.asarray(result.closest_failure) if len(result.closest_failure) else None
    bracket = SimpleNamespace(radius=result.radius_lower, radius_upper=result.radius_upper,
                              closest_failure=closest if result.certified else None)
    png = plot_grid(grid, out / f"{args.experiment}_map.png", bracket,
                    title=f"{args.experiment}: {args.grid}x{args.grid} brute-force grid and minRad's two ends")
    fails = int((~grid.recovered).sum())
    cf = grid.closest_failure_norm
    print(f"[demo] brute-force map: {fails} of {grid.recovered.size} grid nodes fail, the closest at "
          f"|u| = {'none' if cf is None else f'{cf:.4f}'} ({time.monotonic() - t0:.1f} s): {png}")


def _stop(server: subprocess.Popen, status: int) -> int:
    """SIGINT the server like Ctrl-C and require a clean exit (code 0) within 20 s."""
    if server.poll() is None:
        server.send_signal(signal.SIGINT)
    try:
        code = server.wait(timeout=20)
    except subprocess.TimeoutExpired:
        server.kill()
        print("[demo] minrad_server did not stop within 20 s after SIGINT", file=sys.stderr)
        return 1
    print(f"[demo] minrad_server stopped (exit code {code})")
    return status if code == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
