"""``robustness send | echo | replay``: the commands that need ROS 2 (``./run.sh -- ...``).

``send`` and ``echo`` talk to running nodes over DDS: the embedded set-up has no ``ros2``
tool, and these are its equivalents of ``ros2 action send_goal /minrad`` (and ``/optimize``),
``ros2 topic pub /disturbance``, ``ros2 service call /evaluate`` and ``ros2 topic echo``.
Ctrl-C or SIGTERM on a sent goal cancels it by id, waits (bounded) for the server to
acknowledge, prints one line and exits 130; on ``echo`` they end it with status 0. No server
(said after 2 s, given up after ``--wait``), a server that leaves the graph mid-goal (within
seconds, also when it was killed) and a service that is not there end ``send`` with one line
on stderr and status 1. ``replay`` runs the replay node on a log. Registered by
:func:`add_ros_commands`; ROS is imported only when one of them runs.
"""

from __future__ import annotations

import json
import math

from ..core.minrad.wording import brief, lower_end, upper_end
from ..core.model.minrad_settings import LOG_MODES
from .common import UsageError, add_command, parameter_values

TOPICS = {  # topic -> (package.module, type name, latched: the publisher keeps the last message)
    "status": ("robustness_interfaces.msg", "SimulatorStatus", True),
    "outcome": ("robustness_interfaces.msg", "TrialOutcome", False),
    "joint_states": ("sensor_msgs.msg", "JointState", False),
    "base_pose": ("geometry_msgs.msg", "PoseStamped", False),
    "robot_description": ("std_msgs.msg", "String", True),
    "tf": ("tf2_msgs.msg", "TFMessage", False),
}


def _name_values(items: list[str]) -> tuple[list[str], list[float]]:
    names, values = [], []
    for item in items:
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or not name or not math.isfinite(number):
            raise ValueError(f"disturbance {item!r}: expected NAME=NUMBER, e.g. push_x=150")
        names.append(name)
        values.append(number)
    return names, values


def feedback_line(fb) -> str:
    step = f"{fb.phase} " if fb.phase else ""
    return (f"[feedback] {step}iteration {fb.iteration + 1}  radius {fb.radius:.4f}  "
            f"R_hi {fb.radius_upper:.4f}  R_lo {fb.radius_lower:.4f}  samples {fb.samples_done}/{fb.samples_total}  "
            f"failures {fb.failures}  simulations {fb.simulations}")


def result_lines(experiment: str, result, units=()) -> list[str]:
    """A MinRad result message in words: the certified upper end, the statistical lower end, p(r)."""
    bound = result.failure_fraction_bound if result.lower_samples else None
    lines = [f"[result] {experiment} (strategy {result.strategy}, {result.simulations} simulations): "
             + upper_end(result.radius_upper, result.certified, result.dimension_names, result.closest_failure,
                         result.critical_direction, units),
             "[result] " + lower_end(result.radius_lower, result.lower_samples, bound, result.confidence,
                                     result.ball_radius, result.ball_samples,
                                     result.ball_failure_fraction_bound if result.ball_samples else None)]
    if len(result.profile_radius):
        lines.append("[result] p(r) " + "  ".join(
            f"{r:.4g}: {f}/{n}" for r, n, f in sorted(zip(result.profile_radius, result.profile_samples,
                                                          result.profile_failures, strict=True))))
    lines += [f"[result] warning: {w}" for w in result.warnings]
    if result.log_path:
        lines.append(f"[result] trajectories logged to {result.log_path}")
    return lines


def _units(experiment: str) -> list[str]:
    """The units of an experiment's disturbances, when this machine can load it (else none)."""
    from ..core.model.experiment import ExperimentError, load_experiment

    try:
        return [d.unit for d in load_experiment(experiment).space.dimensions]
    except ExperimentError:
        return []


def _failed(args, exc) -> int:
    """The one line (on stderr) a send that could not finish ends with; status 1."""
    import sys

    print(f"robustness send {args.what}: error: {exc}", file=sys.stderr, flush=True)
    return 1


def _waiting(action: str):
    """What ``send`` prints while no ``action`` server is found yet."""
    def on_waiting(seconds: float) -> None:
        import sys

        from ..nodes.client import graph_hint

        print(f"[waiting] no {action} action server found yet ({seconds:.0f} s; {graph_hint()}); start one, e.g. "
              f"`ros2 run robustness_ros {'minrad_server' if action.endswith('minrad') else 'optimizer_node'}`",
              file=sys.stderr, flush=True)
    return on_waiting


def cmd_send_minrad(args) -> int:
    from ..nodes.client import GoalInterrupted, send_minrad_goal
    from ..nodes.minrad_messages import minrad_goal

    goal = minrad_goal(args.experiment, parameter_values(args), samples=args.samples,
                       iterations=args.iterations, max_radius=args.max_radius, strategy=args.strategy,
                       seed=args.seed, log_mode=args.log_mode)
    goal.backend = args.backend or ""
    goal.simulators = list(args.simulator or [])
    last = [None]

    def on_feedback(fb):
        key = (fb.iteration, fb.samples_done, fb.radius_lower, fb.radius_upper)
        if key != last[0] and not args.json:
            last[0] = key
            print(feedback_line(fb), flush=True)

    try:
        result = send_minrad_goal(goal, on_feedback, timeout=args.timeout, discovery_timeout=args.wait,
                                  on_waiting=_waiting("minrad"))
    except GoalInterrupted as stop:
        partial = stop.result
        bracket = (f"; partial result {brief(partial.radius_lower, partial.radius_upper)} after "
                   f"{partial.simulations} simulations") if partial is not None else ""
        return _interrupted(stop, bracket)
    except (TimeoutError, RuntimeError) as exc:  # no server, the server left, a timeout
        return _failed(args, exc)
    if args.json:
        fields = result.get_fields_and_field_types()
        print(json.dumps({k: _plain(getattr(result, k)) for k in fields}, indent=2))
    elif result.success:
        print("\n".join(result_lines(args.experiment, result, _units(args.experiment))))
    else:
        partial = (f"; partial result {brief(result.radius_lower, result.radius_upper)} after "
                   f"{result.simulations} simulations") if result.simulations else ""
        print(f"[result] {result.message}{partial}")
    return 0 if result.success else 1


def _interrupted(stop, detail: str = "") -> int:
    """The one line a signal ends a sent goal with; exit status 130 (as for Ctrl-C)."""
    import signal

    if stop.goal_id is None:
        print(f"[interrupted] {signal.Signals(stop.signum).name}: no goal was sent (no action server had been found)",
              flush=True)
        return 130
    state = "cancelled (the server acknowledged)" if stop.acknowledged else \
        "cancel requested (no acknowledgement within 10 s)"
    print(f"[interrupted] {signal.Signals(stop.signum).name}: goal {stop.goal_id} {state}{detail}", flush=True)
    return 130


def cmd_send_optimize(args) -> int:
    from robustness_interfaces.action import Optimize

    from ..nodes.client import GoalInterrupted, send_goal

    goal = Optimize.Goal(experiment=args.experiment or "", resume=args.resume or "")
    for name in ("method", "budget", "popsize", "samples", "iterations", "seed", "max_generations", "backend"):
        value = getattr(args, name)
        if value is not None:
            setattr(goal, name, value)

    def on_feedback(fb):
        if not args.json:
            best = ", ".join(f"{v:.4g}" for v in fb.best_parameters)
            print(f"[feedback] generation {fb.generation}  evaluations {fb.evaluations}/{fb.budget}  "
                  f"best R* {fb.best_radius:.4g} at ({best})  sigma {fb.sigma:.3g}", flush=True)

    try:
        result = send_goal(Optimize, args.action, goal, on_feedback, timeout=args.timeout,
                           discovery_timeout=args.wait, on_waiting=_waiting(args.action))
    except GoalInterrupted as stop:
        partial = stop.result
        detail = (f"; best R* so far {partial.best_radius_lower:.4g} after {partial.evaluations} evaluations"
                  if partial is not None and partial.evaluations else "")
        return _interrupted(stop, detail)
    except (TimeoutError, RuntimeError) as exc:  # no server, the server left, a timeout
        return _failed(args, exc)
    if args.json:
        fields = result.get_fields_and_field_types()
        print(json.dumps({k: _plain(getattr(result, k)) for k in fields}, indent=2))
    elif result.success:
        best = ", ".join(f"{n} = {v:.5g}" for n, v in zip(result.parameter_names, result.best_parameters,
                                                          strict=True))
        print(f"[result] best {best}: {brief(result.best_radius_lower, result.best_radius_upper)} "
              f"after {result.evaluations} evaluations in {result.generations} generations ({result.message})")
        print(f"[result] report {result.report_path}")
    else:
        print(f"[result] {result.message}")
    return 0 if result.success else 1


def _plain(value):
    if isinstance(value, (str, bool, int, float)):
        return value
    return [_plain(v) for v in value]


def cmd_send_disturbance(args) -> int:
    from robustness_interfaces.msg import Disturbance

    from ..nodes.client import publish_once

    names, values = _name_values(args.values)
    matched = publish_once(args.topic, Disturbance(names=names, values=values))
    print(f"published on {args.topic}" + ("" if matched else " (no subscriber was found within 10 s)"))
    return 0 if matched else 1


def cmd_send_evaluate(args) -> int:
    from robustness_interfaces.msg import Disturbance
    from robustness_interfaces.srv import Evaluate

    from ..nodes.client import call_service

    names, values = _name_values(args.values)
    try:
        response = call_service(Evaluate, args.service, Evaluate.Request(disturbance=Disturbance(names=names,
                                                                                                values=values)),
                                discovery_timeout=args.wait)
    except TimeoutError as exc:
        return _failed(args, exc)
    if not response.success:
        print(f"rejected: {response.message}")
        return 1
    o = response.outcome
    verdict = "recovered" if o.recovered else f"failed ({o.reason})"
    print(f"{verdict} after {o.sim_duration:.3f} s simulated ({o.wall_duration:.3f} s wall); |u| = {o.radius:.4f}")
    return 0


def cmd_echo(args) -> int:
    import importlib

    if args.topic not in TOPICS:
        raise ValueError(f"topic {args.topic!r}: one of {sorted(TOPICS)}")
    module, name, latched = TOPICS[args.topic]
    msg_type = getattr(importlib.import_module(module), name)
    from rclpy.qos import DurabilityPolicy, QoSProfile

    from ..nodes.client import echo

    # as `ros2 topic echo` matches a transient-local publisher: a late start still gets the current state
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL) if latched else 10
    n = echo(args.topic, msg_type, lambda m: print(m, flush=True), count=args.count, timeout=args.timeout, qos=qos)
    return 0 if n or not args.count else 1  # ended by Ctrl-C or SIGTERM: 0


def cmd_replay(args) -> int:
    """Run the replay node on a log."""
    if not args.rate > 0:
        raise UsageError(f"--rate: must be > 0, got {args.rate}")
    from ..core.logs.reader import open_log

    with open_log(args.log) as log:  # a missing or broken log is a usage error, before ROS starts
        if args.trial >= 0:
            log.trial(args.trial)
    from ..nodes.replay_node import main as replay_main

    return replay_main(["replay", "--ros-args", "-p", f"log:={args.log}", "-p", f"trial:={args.trial}",
                        "-p", f"rate:={float(args.rate)}", "-p", f"loop:={'true' if args.loop else 'false'}"])


def add_ros_commands(subparsers) -> None:
    """Register ``send`` (minrad / disturbance / evaluate), ``echo`` and ``replay``."""
    send = subparsers.add_parser("send", help="send a MinRad goal, a disturbance or an Evaluate request to "
                                 "running nodes over DDS", description=__doc__.split("\n\n")[0])
    kinds = send.add_subparsers(dest="what", required=True, metavar="WHAT")
    p = kinds.add_parser("minrad", help="a MinRad goal to minrad_server; prints feedback and the result")
    p.set_defaults(func=cmd_send_minrad)
    p.add_argument("experiment")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="design parameter (repeatable)")
    p.add_argument("--samples", type=int)
    p.add_argument("--iterations", type=int)
    p.add_argument("--max-radius", type=float)
    p.add_argument("--strategy")
    p.add_argument("--seed", type=int)
    p.add_argument("--log-mode", choices=LOG_MODES)
    p.add_argument("--backend", choices=("ros",), help="ros: every trial an evaluate request to a simulator node "
                   "(spawned by the server unless --simulator names running ones; docs/simulator_contract.md)")
    p.add_argument("--simulator", action="append", metavar="NAMESPACE",
                   help="a running simulator node to measure with, e.g. /sim_a (repeatable; implies --backend ros)")
    p.add_argument("--timeout", type=float, default=3600.0, help="cancel the goal after this many seconds")
    p.add_argument("--wait", type=float, default=30.0, help="seconds to wait for the action server (default 30)")
    p.add_argument("--json", action="store_true", help="print the result message as JSON")
    p = kinds.add_parser("optimize", help="an Optimize goal to optimizer_node; prints feedback per generation "
                         "and the result")
    p.set_defaults(func=cmd_send_optimize)
    p.add_argument("experiment", nargs="?", help="experiment (omit with --resume)")
    p.add_argument("--method", choices=("cmaes", "grid"))
    p.add_argument("--budget", type=int)
    p.add_argument("--popsize", type=int)
    p.add_argument("--samples", type=int)
    p.add_argument("--iterations", type=int)
    p.add_argument("--seed", type=int)
    p.add_argument("--generations", dest="max_generations", type=int)
    p.add_argument("--backend", choices=("ros",), help="ros: each candidate's trials run on simulator_node "
                   "processes the minrad server spawns with that candidate's design")
    p.add_argument("--resume", metavar="RUN_ID", help="run id (the name of its run directory under the optimizer "
                   "node's output_directory) of an interrupted optimisation to continue")
    p.add_argument("--action", default="optimize", help="the Optimize action's name")
    p.add_argument("--timeout", type=float, default=86400.0, help="cancel the goal after this many seconds")
    p.add_argument("--wait", type=float, default=30.0, help="seconds to wait for the action server (default 30)")
    p.add_argument("--json", action="store_true", help="print the result message as JSON")
    p = kinds.add_parser("disturbance", help="publish a Disturbance for simulator_node")
    p.set_defaults(func=cmd_send_disturbance)
    p.add_argument("values", nargs="+", metavar="NAME=VALUE", help="physical values, e.g. push_x=150")
    p.add_argument("--topic", default="disturbance")
    p = kinds.add_parser("evaluate", help="call simulator_node's Evaluate service and print the outcome")
    p.set_defaults(func=cmd_send_evaluate)
    p.add_argument("values", nargs="+", metavar="NAME=VALUE")
    p.add_argument("--service", default="evaluate", help="the Evaluate service, e.g. /sim_a/evaluate")
    p.add_argument("--wait", type=float, default=10.0, help="seconds to wait for the service (default 10)")
    p = subparsers.add_parser("echo", help="print messages a node publishes (status, outcome, joint_states, "
                              "base_pose, robot_description, tf)")
    p.set_defaults(func=cmd_echo)
    p.add_argument("topic", help=f"one of {', '.join(sorted(TOPICS))}")
    p.add_argument("--count", type=int, default=0, help="stop after N messages (0 = until Ctrl-C or SIGTERM)")
    p.add_argument("--timeout", type=float, default=0.0, help="stop after S seconds (0 = no limit)")
    p = add_command(subparsers, "replay", cmd_replay, "republish logged trials on joint_states over ROS 2 (replay_node)")
    p.add_argument("log", help="MCAP log of a run")
    p.add_argument("--trial", type=int, default=-1, help="trial id (default: every trial with a trajectory)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed (default: recorded timing)")
    p.add_argument("--loop", action="store_true", help="start again at the end")
