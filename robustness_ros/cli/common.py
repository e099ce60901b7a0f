"""What every ``robustness`` subcommand shares: the usage error, ``key=value`` arguments,
the experiment arguments, registering a subcommand, the progress bar and keeping stdout
for the result.

Each command module (``minrad_commands``, ``optimize_commands``, ``log_commands``,
``ros_commands``) imports from here and registers its own subcommands; :mod:`.main`
only assembles the parser and maps errors to exit statuses.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Mapping

from ..core.model.experiment import Experiment, ExperimentError, load_experiment
from ..core.model.minrad_settings import SETTINGS
from ..core.model.options import RequestError
from ..core.model.spaces import SpaceError
from ..core.systems.registry import check_system

USAGE_ERRORS = (ExperimentError, SpaceError, RequestError)  # bad input: exit status 2


class UsageError(ValueError):
    """A bad command-line value (exit status 2)."""


def key_values(items: list[str] | None, flag: str) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}``; a malformed item names ``flag``."""
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UsageError(f"{flag} {item!r}: expected key=value")
        out[key.strip()] = value.strip()
    return out


def parameter_values(args) -> dict[str, float]:
    """The ``--param name=value`` design parameters as numbers."""
    params = {}
    for name, value in key_values(args.param, "--param").items():
        try:
            params[name] = float(value)
        except ValueError:
            raise UsageError(f"--param {name}={value!r}: expected a number") from None
    return params


def load_experiment_arg(args, overrides: Mapping[str, object] | None = None) -> Experiment:
    """The experiment the positional argument names, with ``--set`` (and ``overrides``) applied,
    its system's options checked."""
    experiment = load_experiment(args.experiment, {**key_values(args.set, "--set"), **(overrides or {})})
    check_system(experiment)
    return experiment


def experiment_args(p: argparse.ArgumentParser) -> None:
    """The arguments of every command that runs an experiment."""
    p.add_argument("experiment", help="experiment name (see `robustness experiments`) or path to a YAML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override an experiment field by dotted path, e.g. minrad.samples=32 (repeatable)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="design parameter value in physical units (repeatable)")
    p.add_argument("--workers", type=int, help=SETTINGS["workers"].help())
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_command(subparsers, name: str, func: Callable, help: str) -> argparse.ArgumentParser:
    """Add a subcommand whose ``func(args) -> exit status`` runs it."""
    p = subparsers.add_parser(name, help=help, description=help)
    p.set_defaults(func=func)
    return p


def progress(total: float | None, desc: str, quiet: bool, unit: str = "sim"):
    """Progress on stderr with the time left (:class:`.progress.Progress`): a bar on a
    terminal, a line every 10 s elsewhere, nothing with ``--quiet``."""
    from .progress import Progress

    return Progress(total, desc, quiet, unit)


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
