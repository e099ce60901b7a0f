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

    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from robustness_interfaces.action import MinRad

    server = subprocess.Popen(  # its log goes to stderr; stdout only has pybullet's banner
        [sys.executable, "-m", "robustness_ros.nodes.minrad_server", "--ros-args",
         "-p", f"workers:={args.workers}", "-p", f"log_directory:={out / 'logs'}"],
        stdout=subprocess.DEVNULL,
    )
    print(f"[demo] started minrad_server (pid {server.pid}, {args.workers} workers, "
          f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, discovery {os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']})")
    rclpy.init()
    node = Node("robustness_demo")
    client = ActionClient(node, MinRad, "minrad")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    status = 1
    try:
        if not client.wait_for_server(timeout_sec=60.0):
            print("[demo] minrad action server did not appear over DDS within 60 s", file=sys.stderr)
            return 1
        print("[demo] found the minrad action server over DDS; sending a goal")
        goal = MinRad.Goal(experiment=args.experiment, samples=args.samples, iterations=args.iterations,
                           seed=args.seed, log_mode="all")
        t0 = time.monotonic()
        last = [None]

        def on_feedback(msg):
            fb = msg.feedback
            key = (fb.iteration, fb.samples_done, fb.radius_lower, fb.radius_upper)
            if key == last[0]:
                return
            last[0] = key
            print(f"[feedback] iteration {fb.iteration + 1}/{fb.iterations}  radius {fb.radius:.4f}  "
                  f"bracket [{fb.radius_lower:.4f}, {fb.radius_upper:.4f}]  samples {fb.samples_done}/{fb.samples_total}"
                  f"  failures {fb.failures}  simulations {fb.simulations}", flush=True)

        send = client.send_goal_async(goal, feedback_callback=on_feedback)
        executor.spin_until_future_complete(send, timeout_sec=30.0)
        handle = send.result()
        if handle is None or not handle.accepted:
            print("[demo] the goal was not accepted", file=sys.stderr)
            return 1
        result_future = handle.get_result_async()
        executor.spin_until_future_complete(result_future, timeout_sec=args.timeout)
        if not result_future.done():
            print(f"[demo] no result within {args.timeout} s; cancelling", file=sys.stderr)
            cancel = handle.cancel_goal_async()
            executor.spin_until_future_complete(cancel, timeout_sec=10.0)
            return 1
        result = result_future.result().result
        elapsed = time.monotonic() - t0
        if not result.success:
            print(f"[demo] MinRad failed: {result.message}", file=sys.stderr)
            return 1
        print(_summary(args.experiment, result, elapsed))
        png = out / f"{args.experiment}_minrad_history.png"
        _plot_history(result, png, args.experiment)
        print(f"[demo] radius history: {png}")
        if args.grid:
            _grid_map(args, result, out)
        status = 0
    finally:
        client.destroy()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        status = _stop(server, status)
    return status


def _summary(experiment, result, elapsed) -> str:
    lines = [
        f"[result] {experiment}: minimal radius R* in [{result.radius_lower:.4f}, {result.radius_upper:.4f}] "
        f"(resolution {result.resolution:.4f}), {result.simulations} simulations, {elapsed:.1f} s",
        f"[result] at R = {result.radius_lower:.4f} the failing fraction is below {result.failure_fraction_bound:.3f} "
        f"with {result.confidence:.0%} confidence",
    ]
    if len(result.closest_failure):
        pairs = ", ".join(f"{n}={v:.3g}" for n, v in zip(result.dimension_names, result.closest_failure, strict=True))
        lines.append(f"[result] closest failing disturbance: {pairs} (normalised norm {result.closest_failure_norm:.4f})")
    for w in result.warnings:
        lines.append(f"[result] warning: {w}")
    if result.log_path:
        lines.append(f"[result] trajectories logged to {result.log_path}")
    return "\n".join(lines)


def _plot_history(result, path: Path, experiment: str) -> None:
    from .core.plots import plot_bisection_history

    plot_bisection_history(list(result.history), list(result.history_recovered), result.radius_lower,
                           result.radius_upper, path, title=f"{experiment}: minRad bisection")


def _grid_map(args, result, out: Path) -> None:
    """Brute-force map of a 2-D D with the goal's bracket over it (core calls, no ROS)."""
    import functools
    from types import SimpleNamespace

    import numpy as np

    from .core.brute_force import grid_map
    from .core.experiment import load_experiment
    from .core.plots import plot_grid
    from .core.pool import ExperimentSystemFactory, make_pool

    experiment = load_experiment(args.experiment)
    if experiment.space.dim != 2:
        return
    t0 = time.monotonic()
    factory = ExperimentSystemFactory.from_experiment(experiment)
    from .cli import stdout_to_stderr

    with stdout_to_stderr(), make_pool(args.workers) as pool:  # keep pybullet's banner out of the output
        evaluate = functools.partial(pool.evaluate, factory, parameters=experiment.parameters.defaults())
        grid = grid_map(evaluate, experiment.space, args.grid)
    closest = np.asarray(result.closest_failure) if len(result.closest_failure) else None
    bracket = SimpleNamespace(radius=result.radius_lower, radius_upper=result.radius_upper, closest_failure=closest)
    png = plot_grid(grid, out / f"{args.experiment}_map.png", bracket,
                    title=f"{args.experiment}: {args.grid}x{args.grid} brute-force grid and the minRad bracket")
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
