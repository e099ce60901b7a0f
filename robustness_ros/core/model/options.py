"""Typed, validated fields of an experiment: the one reader every section and every system uses.

An experiment's sections (``minrad``, ``log`` ...) and a system's ``system.settings`` and
``failure`` tables are read field by field; every error is an :class:`ExperimentError`
naming the dotted field (``minrad.samples``, ``system.settings.kp``, ``failure.max_roll``).
A system declares its tables once as ``{name: Option(...)}`` and :func:`read_options` checks
them, so a bad option is refused when the experiment is loaded, before any simulation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


class ExperimentError(ValueError):
    """An invalid experiment file, field or override; the message names the field."""


class RequestError(ValueError):
    """A request field (a goal's, a CLI flag's, a keyword argument's) is invalid; ``field``
    names it (e.g. ``samples``)."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"{field_name}: {message}")
        self.field = field_name
        self.reason = message


def _number(value: Any, where: str, integer: bool = False):
    if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
        raise ExperimentError(f"{where}: expected {'an integer' if integer else 'a number'}, got {value!r}")
    if not integer:
        value = float(value)
        if not math.isfinite(value):
            raise ExperimentError(f"{where}: must be finite, got {value!r}")
    return value


def check_value(value: Any, where: str, kind: type, *, positive: bool = False, nonneg: bool = False,
                choices: tuple = (), items: type | None = None) -> Any:
    """``value`` checked to be of ``kind`` (float, int, str, bool, dict, list) and the
    constraints; errors name ``where``. A list's entries are checked as ``items`` (float:
    finite numbers, sign constraints apply to each; str: strings)."""
    if kind is float or kind is int:
        value = _number(value, where, integer=kind is int)
    elif kind is list:
        if not isinstance(value, list):
            raise ExperimentError(f"{where}: expected a list, got {value!r}")
        if items is float:
            value = [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]
            if positive and not all(v > 0 for v in value):
                raise ExperimentError(f"{where}: every value must be > 0, got {value!r}")
            if nonneg and not all(v >= 0 for v in value):
                raise ExperimentError(f"{where}: every value must be >= 0, got {value!r}")
            return value
        if items is str and not all(isinstance(v, str) for v in value):
            raise ExperimentError(f"{where}: expected a list of names, got {value!r}")
        return value
    elif kind is bool:
        if not isinstance(value, bool):
            raise ExperimentError(f"{where}: expected true or false, got {value!r}")
    elif kind is dict:
        if not isinstance(value, dict):
            raise ExperimentError(f"{where}: expected a mapping, got {value!r}")
    elif not isinstance(value, kind):
        raise ExperimentError(f"{where}: expected a {kind.__name__}, got {value!r}")
    if choices and value not in choices:
        raise ExperimentError(f"{where}: {value!r} is not one of {list(choices)}")
    if positive and not value > 0:
        raise ExperimentError(f"{where}: must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise ExperimentError(f"{where}: must be >= 0, got {value!r}")
    return value


def read_field(doc: Mapping, key: str, path: str, kind, default: Any = ..., *, positive=False, nonneg=False,
               choices: tuple = (), items: type | None = None):
    """``doc[key]`` checked by :func:`check_value`; missing (or null) takes ``default``
    (required when there is none). Errors name the dotted field ``path.key``."""
    full = f"{path}.{key}" if path else key
    if key not in doc or doc[key] is None:
        if default is ...:
            raise ExperimentError(f"{full}: required field is missing")
        return default
    return check_value(doc[key], full, kind, positive=positive, nonneg=nonneg, choices=choices, items=items)


def reject_unknown(doc: Mapping, allowed, path: str) -> None:
    """Raise naming ``path`` and the fields of ``doc`` that are not in ``allowed``."""
    unknown = set(doc) - set(allowed)
    if unknown:
        where = f"{path}: " if path else ""
        raise ExperimentError(f"{where}unknown field(s) {sorted(unknown)}; allowed: {sorted(allowed)}")


@dataclass(frozen=True)
class Option:
    """One declared field of a system's ``settings`` or ``failure`` table: its default
    (``None`` = optional, unset), type, sign constraint, allowed ``choices`` and, for a
    list, the type of its ``items``; ``doc`` says what it means and its unit."""

    default: Any
    kind: type = float
    positive: bool = False
    nonneg: bool = False
    choices: tuple = ()
    items: type | None = float
    doc: str = ""

    def read(self, doc: Mapping, key: str, path: str) -> Any:
        return read_field(doc, key, path, self.kind, self.default, positive=self.positive, nonneg=self.nonneg,
                          choices=self.choices, items=self.items)


def read_options(doc: Mapping | None, options: Mapping[str, Option], path: str) -> dict[str, Any]:
    """Every option of ``options`` from ``doc`` (missing ones take their default); unknown
    names, wrong types, bad signs and bad choices raise :class:`ExperimentError` naming
    ``path.name``."""
    doc = dict(doc or {})
    reject_unknown(doc, options, path)
    return {name: opt.read(doc, name, path) for name, opt in options.items()}
