"""Typed, validated option tables for the pybullet systems (``system.settings``, ``failure``).

A system declares its options once as ``{name: Option(...)}``; :func:`read_options` checks
types, signs and unknown names with the experiment loader's field readers, so every error
names the dotted field (``system.settings.kp``, ``failure.max_roll``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...model.experiment import ExperimentError, read_field, reject_unknown


@dataclass(frozen=True)
class Option:
    """One named option: its type (``float``, ``int``, ``str``, ``bool``, ``list``), default
    and sign constraint; ``choices`` restricts a string."""

    kind: type
    default: Any
    positive: bool = False
    nonneg: bool = False
    choices: tuple[str, ...] = ()
    help: str = ""


def read_options(doc: Mapping | None, options: Mapping[str, Option], path: str) -> dict[str, Any]:
    """Options from ``doc`` (missing ones take their default); unknown names, wrong types,
    bad signs and bad choices raise :class:`ExperimentError` naming ``path.name``."""
    doc = dict(doc or {})
    reject_unknown(doc, set(options), path)
    values = {}
    for name, opt in options.items():
        value = read_field(doc, name, path, opt.kind, opt.default, positive=opt.positive, nonneg=opt.nonneg)
        if opt.choices and value not in opt.choices:
            raise ExperimentError(f"{path}.{name}: {value!r} is not one of {list(opt.choices)}")
        values[name] = value
    return values
