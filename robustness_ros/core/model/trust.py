"""What a request may make this process read, import or resume: one frozen :class:`LoadPolicy`.

The CLI and the Python API act for the user who runs them: any experiment file, any
``module:Class`` system type, any run directory (:data:`FULL_TRUST`, the default everywhere).
A ROS goal comes from whoever reaches the node's DDS domain, so the nodes pass
:meth:`LoadPolicy.for_goals`, which allows

- experiment files only inside the package's config directories (where experiment names
  resolve) and the operator's directories, compared after resolving the path (``..`` and
  symlinks out of them are refused), and refused before the file is opened or looked at;
- only this package's system types (the names of ``core/systems/registry.SYSTEM_TYPES``, or
  the import path of a class under ``robustness_ros.core.systems``; any other ``module:Class``
  only when the operator allows it), checked before anything is imported;
- resuming only a run id: a directory directly inside the runs directory, not a symlink,
  owned by this process's user, whose checkpoint is a plain file of this user and holds no
  string among its pycma options (pycma evaluates those as expressions: its word filter stops
  imports, not ``10**10**10``).

A refusal is a :class:`NotAllowed` (an :class:`ExperimentError`, so every caller that names
a request's ``experiment`` field on a bad experiment names it on this too); its message says
what is allowed, never what the refused file holds.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from .options import ExperimentError
from .share import config_dirs, share_dirs

EXPERIMENT_SUFFIXES = (".yaml", ".yml")
EXPERIMENTS_PARAMETER = "experiment_directories"  # the nodes' parameters the refusals point to
CUSTOM_SYSTEMS_PARAMETER = "allow_custom_systems"
OWN_SYSTEMS = "robustness_ros.core.systems."  # the package's own system modules: not custom


class NotAllowed(ExperimentError):
    """A request asked for something its policy does not allow; the message says what is."""


def user_experiment_dir() -> Path:
    """The user's own experiment directory goals may load from by default:
    ``$XDG_CONFIG_HOME/robustness_ros/experiments`` (``~/.config/robustness_ros/experiments``)."""
    base = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(base) / "robustness_ros" / "experiments"


def default_goal_experiment_dirs() -> list[Path]:
    """The directories goals may load experiment files from unless the operator says
    otherwise (beyond the package's config directories, always allowed): the user's own
    (:func:`user_experiment_dir`) and the package's ``examples/``."""
    return [user_experiment_dir(), *share_dirs("examples")]


def _resolved(path: str | os.PathLike) -> Path:
    return Path(os.path.abspath(os.path.expanduser(path))).resolve()


@dataclass(frozen=True)
class LoadPolicy:
    """What a request may load. ``experiment_dirs`` None: any experiment file;
    ``custom_systems``: ``module:Class`` system types may be imported; ``runs_only``:
    ``resume`` names a run id under the runs directory (see the module docstring)."""

    experiment_dirs: tuple[Path, ...] | None = None
    custom_systems: bool = True
    runs_only: bool = False

    @classmethod
    def for_goals(cls, experiment_dirs: Iterable[str | os.PathLike], custom_systems: bool = False) -> LoadPolicy:
        """The policy of goals: files in the package's config directories and
        ``experiment_dirs`` (resolved now), custom system types only if ``custom_systems``,
        resume by run id."""
        dirs = [_resolved(d) for d in [*config_dirs(), *experiment_dirs] if str(d)]
        return cls(tuple(dict.fromkeys(dirs)), bool(custom_systems), True)

    def check_file(self, path: str | os.PathLike) -> None:
        """Refuse an experiment file outside the allowed directories (before it is opened)."""
        if self.experiment_dirs is None:
            return
        try:
            resolved = _resolved(path)
        except (OSError, ValueError, RuntimeError):  # a NUL byte, a symlink loop
            resolved = None
        if resolved is not None and any(resolved.is_relative_to(d) for d in self.experiment_dirs):
            return
        raise NotAllowed(f"{str(path)!r} is not in a directory this node loads experiment files from (the "
                         f"package's config/ and its parameter {EXPERIMENTS_PARAMETER}); name an experiment "
                         "or put the file there")

    def check_document(self, doc) -> None:
        """Refuse an experiment document naming a ``module:Class`` system type outside this
        package, unless custom systems are allowed (before anything imports it). A type without
        ``:`` is a registered name: nothing it names can be imported but the registry's own."""
        if self.custom_systems or not isinstance(doc, Mapping) or not isinstance(doc.get("system"), Mapping):
            return
        kind = doc["system"].get("type")
        if isinstance(kind, str) and ":" in kind and not kind.startswith(OWN_SYSTEMS):
            raise NotAllowed(f"system.type: {kind!r}: custom system types ('module:Class') are not allowed here "
                             f"(the node's parameter {CUSTOM_SYSTEMS_PARAMETER} is false); name one of this "
                             "package's system types (core/systems/registry.py)")

    def run_directory(self, resume: str | os.PathLike, runs_dir: str | os.PathLike) -> Path:
        """The run directory ``resume`` names: as given with full trust, else the run id's
        directory directly inside ``runs_dir`` (no path, no symlink, this user's)."""
        if not self.runs_only:
            return Path(resume)
        name = str(resume)
        if name in ("", ".", "..") or any(c in name for c in ("/", "\\", "\0")):
            raise NotAllowed(f"{name!r} is not a run id: give the name of a run directory inside the node's "
                             "output directory (the folder of a result's report_path), not a path")
        path = _resolved(runs_dir) / name
        if path.is_symlink() or not path.is_dir():
            raise NotAllowed(f"no run {name!r} in the node's output directory (a run id is the name of a run "
                             "directory there; symlinks are not followed)")
        self.check_own_file(path)
        return path

    def check_own_file(self, path: Path) -> None:
        """Under ``runs_only``: refuse a symlink or what another user owns (a file of a run directory)."""
        if not self.runs_only:
            return
        try:
            info = path.lstat()
        except OSError as exc:
            raise NotAllowed(f"{path.name}: cannot be read: {exc.strerror or exc}") from None
        if path.is_symlink():
            raise NotAllowed(f"{path.name} is a symlink (a run directory's files are not followed out of it)")
        if info.st_uid != os.getuid():
            raise NotAllowed(f"{path.name} belongs to another user (uid {info.st_uid}): only this node's user's "
                             "runs are resumed")

    def check_options(self, options, where: str) -> None:
        """Under ``runs_only``: refuse strings anywhere in ``options`` (pycma evaluates a
        string option as an expression, e.g. one that never ends)."""
        if not self.runs_only:
            return

        def strings(value) -> bool:
            if isinstance(value, Mapping):
                return any(strings(v) for v in value.values())
            if isinstance(value, (list, tuple)):
                return any(strings(v) for v in value)
            return isinstance(value, str)

        if options is not None and (not isinstance(options, Mapping) or
                                    any(strings(v) for v in options.values())):
            raise NotAllowed(f"{where}: only numbers are resumed from a goal (pycma evaluates strings)")


FULL_TRUST = LoadPolicy()
