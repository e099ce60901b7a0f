"""``robustness``: the command line over the core (no ROS needed but for send, echo, replay).

:func:`build_parser` assembles the subcommands each command module registers (minRad,
optimisation, logs, ROS); :func:`main` runs one. Bad input (an unknown experiment, an
invalid field, a parameter out of bounds) prints one line naming what is wrong and exits
with status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from ..core.evaluation import PoolError
from .common import USAGE_ERRORS, UsageError
from .log_commands import add_log_commands
from .minrad_commands import add_minrad_commands
from .optimize_commands import add_optimize_commands
from .ros_commands import add_ros_commands
from .sigterm import exit_if_terminating, exit_on_sigterm

REGISTER = (
    add_minrad_commands,    # experiments, minrad, grid
    add_optimize_commands,  # optimize, variance (design optimisation)
    add_log_commands,       # inspect, plot, recover (MCAP logs)
    add_ros_commands,       # send, echo (to running nodes over DDS), replay
)
ROS_COMMANDS = frozenset({"replay", "send", "echo"})  # rclpy handles their signals (see .sigterm)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="robustness", description="Robustness (minimal radius R*) of simulated "
                                     "systems to disturbances.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in REGISTER:
        register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; SIGTERM unwinds it like Ctrl-C so its logs are finalised (exit 143)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with contextlib.nullcontext() if args.command in ROS_COMMANDS else exit_on_sigterm():
            status = args.func(args)
            exit_if_terminating()  # SIGTERM's exception was swallowed somewhere: the command still ends 143
            sys.stdout.flush()  # a closed pipe fails here, inside the handler, not at exit
            return status
    except (UsageError, *USAGE_ERRORS, ValueError) as exc:
        print(f"robustness {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except PoolError as exc:  # e.g. a Ray cluster that cannot be joined or has no free CPUs
        print(f"robustness {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"robustness {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`robustness experiments | head`)
        return _broken_pipe()


def _broken_pipe() -> int:
    """Point stdout at /dev/null so the interpreter's final flush cannot fail again, and
    exit as a command killed by SIGPIPE does (141), without a traceback."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return 128 + 13


if __name__ == "__main__":
    sys.exit(main())
