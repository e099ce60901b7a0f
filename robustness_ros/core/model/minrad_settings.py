"""The settings of a minRad run in one table: each setting's default, check and one-line doc.

As pycma's options table does for CMA-ES, :data:`SETTINGS` is the one place a setting is
declared, and everything that reads settings reads it:

- an experiment file's ``minrad`` section (and ``log.mode``) is checked against it when the
  experiment is loaded (``minrad.strategy: foo`` is refused then, naming ``minrad.strategy``);
- a MinRad goal's fields, the ``robustness minrad`` flags with their ``--help``
  (:meth:`Setting.help`) and the Python API's keyword arguments are its names; the comments of
  ``robustness_interfaces/action/MinRad.action`` are its docs, and docs/core.md's settings table
  is :func:`markdown` (tests compare both with it).

:class:`MinRadSettings` is one validated, frozen set of them, built once at the edge and
passed whole. Every default is resolved when it is built, also the ones that follow other
settings (``refine_budget`` is ``samples * iterations`` of the same object unless given;
:meth:`MinRadSettings.replace` derives them again). An invalid value raises a
:class:`RequestError` naming the setting; an experiment file's error names ``minrad.<setting>``
(``log.mode`` for ``log_mode``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from .options import ExperimentError, RequestError, reject_unknown

LOG_MODES = ("off", "trials", "failures", "all")
STRATEGIES = ("critical", "bisection", "adaptive")  # their classes: core/minrad/run.STRATEGY_TYPES
MAX_ITERATIONS = 40  # 2^-40 of max_radius is below any simulation's resolution


# --- checks: a value in, the value normalised out, a ValueError saying what is wrong ---------


def _integer(value, minimum: int) -> int:
    if isinstance(value, bool) or not hasattr(value, "__index__") or int(value) < minimum:
        word = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise ValueError(f"must be {word}, got {value!r}")
    return int(value)


def positive_integer(value) -> int:
    return _integer(value, 1)


def natural(value) -> int:
    return _integer(value, 0)


def iterations(value) -> int:
    n = _integer(value, 1)
    if n > MAX_ITERATIONS:
        raise ValueError(f"{n} is more than {MAX_ITERATIONS} (resolution below 2^-{MAX_ITERATIONS} of max_radius)")
    return n


def positive_number(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ValueError(f"must be a positive finite number, got {value!r}")
    return float(value)


def probability(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
        raise ValueError(f"must be a number in (0, 1), got {value!r}")
    return float(value)


def strategy_name(value) -> str:
    if not isinstance(value, str) or value not in STRATEGIES:
        raise ValueError(f"unknown strategy {value!r}; known: {list(STRATEGIES)}")
    return value


def log_mode(value) -> str:
    if not isinstance(value, str) or value not in LOG_MODES:
        raise ValueError(f"{value!r} is not one of {list(LOG_MODES)}")
    return value


# --- the table --------------------------------------------------------------------------


@dataclass(frozen=True)
class Setting:
    """One row: ``default`` (None: ``derive`` computes it from the settings resolved so far),
    ``check`` (value in, normalised value out, a ValueError naming what is wrong), ``doc`` (one
    line, the goal field's comment), the ``strategy`` that reads it ("" = every run), where an
    experiment file gives it (``file``) and whether a MinRad goal has it (``goal``)."""

    name: str
    default: Any
    check: Callable[[Any], Any]
    doc: str
    kind: type = int
    strategy: str = ""
    derive: Callable[[Any], Any] | None = None
    default_text: str = ""
    file: str = ""
    goal: bool = True

    def validate(self, value):
        """``value`` checked; a :class:`RequestError` naming the setting otherwise."""
        try:
            return self.check(value)
        except ValueError as exc:
            raise RequestError(self.name, str(exc)) from None

    @property
    def flag(self) -> str:
        """Its command-line flag (``--max-radius``)."""
        return "--" + self.name.replace("_", "-")

    @property
    def default_words(self) -> str:
        return self.default_text or str(self.default)

    def help(self) -> str:
        """The ``--help`` line of its flag."""
        where = f"the experiment's {self.file}, else " if self.file else ""
        return f"{self.doc} (default: {where}{self.default_words})"


SETTINGS: dict[str, Setting] = {s.name: s for s in (
    Setting("samples", 16, positive_integer, "samples per sphere (n_s)", file="minrad.samples"),
    Setting("iterations", 8, iterations, "bisection iterations (n_i): resolution max_radius * 2^-n_i",
            file="minrad.iterations"),
    Setting("max_radius", 1.0, positive_number, "R_max, the largest radius tested (normalised)", kind=float,
            file="minrad.max_radius"),
    Setting("strategy", "critical", strategy_name,
            '"critical" (search, refine, verify), "bisection" (the seed\'s) or "adaptive"', kind=str,
            file="minrad.strategy"),
    Setting("seed", 0, natural, "random seed of every draw (>= 0)", file="minrad.seed"),
    Setting("log_mode", "all", log_mode, '"off", "trials", "failures" or "all": what the MCAP log keeps', kind=str,
            file="log.mode"),
    Setting("confidence", 0.95, probability, "confidence of the lower end's statement", kind=float,
            file="minrad.confidence"),
    Setting("refine_budget", None, positive_integer, "critical: simulations for refining failures",
            strategy="critical", derive=lambda s: s.samples * s.iterations, default_text="samples * iterations",
            file="minrad.refine_budget"),
    Setting("verify_samples", None, positive_integer,
            "critical: uniform samples on the sphere below the closest failure", strategy="critical",
            derive=lambda s: 4 * s.samples, default_text="4 * samples", file="minrad.verify_samples"),
    Setting("workers", 1, positive_integer, "worker processes of a CLI or Python API run (the minrad server's "
            "are its parameter)", file="minrad.workers", goal=False),
)}


def _default(name: str):
    return field(default=SETTINGS[name].default)


@dataclass(frozen=True)
class MinRadSettings:
    """How one minRad run samples, what it logs and how many workers run it: the rows of
    :data:`SETTINGS` (see there what each means), validated and with every default resolved."""

    samples: int = _default("samples")
    iterations: int = _default("iterations")
    max_radius: float = _default("max_radius")
    strategy: str = _default("strategy")
    seed: int = _default("seed")
    log_mode: str = _default("log_mode")
    confidence: float = _default("confidence")
    refine_budget: int = _default("refine_budget")
    verify_samples: int = _default("verify_samples")
    workers: int = _default("workers")
    _derived: frozenset = field(default=frozenset(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        derived = []
        for row in SETTINGS.values():
            value = getattr(self, row.name)
            if value is None and row.derive is not None:
                derived.append(row.name)
            else:
                object.__setattr__(self, row.name, row.validate(value))
        for name in derived:  # after the rest: they follow the others
            object.__setattr__(self, name, SETTINGS[name].derive(self))
        object.__setattr__(self, "_derived", frozenset(derived))

    @property
    def derived(self) -> frozenset[str]:
        """The settings whose value follows others because none was given (``refine_budget`` ...)."""
        return self._derived

    @property
    def resolution(self) -> float:
        """The bracket width after every iteration: ``max_radius * 2^-iterations``."""
        return self.max_radius * 2.0 ** -self.iterations

    def replace(self, **changes) -> MinRadSettings:
        """These settings with ``changes`` (validated); a default that follows other settings
        follows them again unless given."""
        unknown = sorted(set(changes) - set(SETTINGS))
        if unknown:
            raise TypeError(f"unknown minRad setting(s) {unknown}; known: {list(SETTINGS)}")
        values = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        values.update({name: None for name in self._derived})
        values.update(changes)
        return MinRadSettings(**values)

    @classmethod
    def for_experiment(cls, experiment, **given) -> MinRadSettings:
        """The experiment's settings (its ``minrad`` section and ``log.mode``) with the ``given``
        ones that are not None or "" applied; raises :class:`RequestError` naming the setting."""
        return experiment.minrad.replace(**{k: v for k, v in given.items()
                                            if v is not None and not (isinstance(v, str) and not v)})

    def own(self, strategy: str) -> dict[str, Any]:
        """The settings only ``strategy`` reads (``refine_budget`` ... for critical)."""
        return {row.name: getattr(self, row.name) for row in SETTINGS.values() if row.strategy == strategy}


def settings_from_file(section: Mapping | None, log_mode: str) -> MinRadSettings:
    """An experiment file's ``minrad`` section (None: absent) with its ``log.mode``, checked;
    an :class:`ExperimentError` names the field (``minrad.samples``)."""
    section = {} if section is None else section
    if not isinstance(section, Mapping):
        raise ExperimentError(f"minrad: expected a mapping, got {section!r}")
    allowed = {row.file.split(".", 1)[1]: row.name for row in SETTINGS.values() if row.file.startswith("minrad.")}
    reject_unknown(section, allowed, "minrad")
    values = {allowed[key]: value for key, value in section.items() if value is not None}
    try:
        return MinRadSettings(**values, log_mode=log_mode)
    except RequestError as exc:
        raise ExperimentError(f"{SETTINGS[exc.field].file}: {exc.reason}") from None


def markdown() -> str:
    """The table as docs/core.md shows it."""
    rows = ["| setting (keyword, goal field) | default | experiment file | CLI flag | what it is |",
            "|---|---|---|---|---|"]
    for s in SETTINGS.values():
        name = f"`{s.name}`" + ("" if s.goal else " (no goal field)")
        rows.append(f"| {name} | {s.default_words} | {f'`{s.file}`' if s.file else '-'} | `{s.flag}` | {s.doc} |")
    return "\n".join(rows)
