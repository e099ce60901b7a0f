"""Disturbance and parameter spaces: named, bounded dimensions and their normalisation.

A disturbance space D has dimensions with physical bounds ``lower <= 0 <= upper``; the
algorithms work in normalised coordinates ``u`` with ``|u_i| <= 1``:
``s_i = u_i * upper_i`` for ``u_i >= 0`` and ``s_i = |u_i| * lower_i`` for ``u_i < 0``.
A one-sided dimension (``lower == 0``) folds negative ``u_i`` onto the positive side.
A parameter space P is a box normalised to ``[0, 1]`` per dimension.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np


class SpaceError(ValueError):
    """An invalid dimension, bound or vector; the message names the offending item."""


def _finite(value: float, what: str) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise SpaceError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise SpaceError(f"{what} must be finite, got {value!r}")
    return value


def _check_names(names: Sequence[str], kind: str) -> None:
    if not names:
        raise SpaceError(f"a {kind} space needs at least one dimension")
    seen = set()
    for name in names:
        if not isinstance(name, str) or not name:
            raise SpaceError(f"{kind} dimension names must be non-empty strings, got {name!r}")
        if name in seen:
            raise SpaceError(f"duplicate {kind} dimension name {name!r}")
        seen.add(name)


@dataclass(frozen=True)
class Dimension:
    """One disturbance dimension: ``lower <= 0 <= upper`` in physical ``unit``.

    ``kind`` tells a system how to apply it (e.g. ``push_x``, ``drop_height``); it defaults
    to the name.
    """

    name: str
    lower: float
    upper: float
    unit: str = ""
    kind: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise SpaceError(f"dimension name must be a non-empty string, got {self.name!r}")
        lower = _finite(self.lower, f"dimension {self.name!r}: lower")
        upper = _finite(self.upper, f"dimension {self.name!r}: upper")
        if lower > 0:
            raise SpaceError(f"dimension {self.name!r}: lower bound {lower} must be <= 0 (zero means no disturbance)")
        if upper < 0:
            raise SpaceError(f"dimension {self.name!r}: upper bound {upper} must be >= 0 (zero means no disturbance)")
        if lower == 0 and upper == 0:
            raise SpaceError(f"dimension {self.name!r}: lower and upper are both 0, the dimension is empty")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        if not self.kind:
            object.__setattr__(self, "kind", self.name)

    @property
    def one_sided(self) -> bool:
        """True when only one sign is physical (e.g. a drop height): negative u folds over."""
        return self.lower == 0 or self.upper == 0


class DisturbanceSpace:
    """An ordered set of disturbance dimensions with normalisation to ``|u_i| <= 1``."""

    def __init__(self, dimensions: Iterable[Dimension]):
        self.dimensions: tuple[Dimension, ...] = tuple(dimensions)
        for dim in self.dimensions:
            if not isinstance(dim, Dimension):
                raise SpaceError(f"expected Dimension objects, got {dim!r}")
        _check_names([d.name for d in self.dimensions], "disturbance")
        self._lower = np.array([d.lower for d in self.dimensions])
        self._upper = np.array([d.upper for d in self.dimensions])

    def __len__(self) -> int:
        return len(self.dimensions)

    def __repr__(self) -> str:
        return f"DisturbanceSpace({list(self.dimensions)!r})"

    @property
    def names(self) -> list[str]:
        return [d.name for d in self.dimensions]

    @property
    def dim(self) -> int:
        return len(self.dimensions)

    def _as_points(self, values, what: str) -> np.ndarray:
        arr = np.asarray(values, dtype=float)
        if arr.shape[-1:] != (self.dim,):
            raise SpaceError(f"{what} must have {self.dim} components ({', '.join(self.names)}), got shape {arr.shape}")
        return arr

    def _side(self, sign_positive: np.ndarray) -> np.ndarray:
        """The bound a point's component scales with: ``upper`` on the positive side,
        ``lower`` on the negative side, the non-zero bound for a one-sided dimension."""
        return np.where(self._lower == 0, self._upper,
                        np.where(self._upper == 0, self._lower,
                                 np.where(sign_positive, self._upper, self._lower)))

    def to_physical(self, u) -> np.ndarray:
        """Map normalised points ``(..., d)`` to physical units (one-sided dimensions fold)."""
        u = self._as_points(u, "normalised disturbance")
        return np.abs(u) * self._side(u >= 0)

    def to_normalized(self, s) -> np.ndarray:
        """Map physical points ``(..., d)`` to normalised units; the inverse of
        :meth:`to_physical` (folded points come back on the positive side)."""
        s = self._as_points(s, "physical disturbance")
        side = self._side(s >= 0)
        two_sided = (self._lower < 0) & (self._upper > 0)
        return np.where(two_sided & (s < 0), -s / side, s / side)

    def vector(self, values: Mapping[str, float] | Sequence[float]) -> np.ndarray:
        """A physical disturbance from a name->value mapping (missing names are 0) or a sequence."""
        if isinstance(values, Mapping):
            unknown = set(values) - set(self.names)
            if unknown:
                raise SpaceError(f"unknown disturbance dimension(s) {sorted(unknown)}; known: {self.names}")
            return np.array([_finite(values.get(n, 0.0), f"disturbance {n!r}") for n in self.names])
        return self._as_points(values, "disturbance")

    def outside(self, s) -> list[str]:
        """For a physical disturbance ``s``, one sentence per dimension outside its bounds
        (empty when ``s`` is in D), e.g. ``angle = 99 rad is outside D: angle in [-3.142, 3.142] rad``."""
        s = self._as_points(s, "disturbance")
        out = []
        for d, v in zip(self.dimensions, s.tolist(), strict=True):
            if not d.lower <= v <= d.upper:
                unit = f" {d.unit}" if d.unit else ""
                out.append(f"{d.name} = {v:.6g}{unit} is outside D: {d.name} in [{d.lower:.6g}, {d.upper:.6g}]{unit}")
        return out


@dataclass(frozen=True)
class Parameter:
    """One design parameter with box bounds and a default, in physical ``unit``."""

    name: str
    lower: float
    upper: float
    default: float | None = None
    unit: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise SpaceError(f"parameter name must be a non-empty string, got {self.name!r}")
        lower = _finite(self.lower, f"parameter {self.name!r}: lower")
        upper = _finite(self.upper, f"parameter {self.name!r}: upper")
        if not lower < upper:
            raise SpaceError(f"parameter {self.name!r}: lower {lower} must be < upper {upper}")
        default = (lower + upper) / 2 if self.default is None else _finite(self.default, f"parameter {self.name!r}: default")
        if not lower <= default <= upper:
            raise SpaceError(f"parameter {self.name!r}: default {default} is outside [{lower}, {upper}]")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "default", default)


class ParameterSpace:
    """An ordered box of design parameters, normalised to ``[0, 1]`` per dimension."""

    def __init__(self, parameters: Iterable[Parameter]):
        self.parameters: tuple[Parameter, ...] = tuple(parameters)
        if self.parameters:
            _check_names([p.name for p in self.parameters], "parameter")
        self._lower = np.array([p.lower for p in self.parameters])
        self._upper = np.array([p.upper for p in self.parameters])

    def __len__(self) -> int:
        return len(self.parameters)

    def __repr__(self) -> str:
        return f"ParameterSpace({list(self.parameters)!r})"

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    @property
    def dim(self) -> int:
        return len(self.parameters)

    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.parameters}

    def to_physical(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return self._lower + x * (self._upper - self._lower)

    def to_normalized(self, p) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return (p - self._lower) / (self._upper - self._lower)

    def as_dict(self, values) -> dict[str, float]:
        """Physical parameter vector -> name->value mapping."""
        return {name: float(v) for name, v in zip(self.names, np.asarray(values, dtype=float), strict=True)}

    def resolve(self, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """Defaults with ``overrides`` applied; unknown names and out-of-bounds values raise
        a :class:`SpaceError` naming the parameter and its bounds."""
        values = self.defaults()
        by_name = {p.name: p for p in self.parameters}
        for name, value in (overrides or {}).items():
            if name not in by_name:
                raise SpaceError(f"unknown parameter {name!r}; known: {self.names or 'none'}")
            p = by_name[name]
            value = _finite(value, f"parameter {name!r}")
            if not p.lower <= value <= p.upper:
                raise SpaceError(f"parameter {name!r} = {value} is outside its bounds [{p.lower}, {p.upper}]")
            values[name] = value
        return values
