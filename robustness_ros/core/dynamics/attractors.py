"""Attractors of undisturbed systems: how they are detected, stored and compared against.

A system settles onto a *fixed point* (standing still) or a *limit cycle* (a periodic
motion under periodic forcing with period ``T = m * dt``). States are compared by RMSE over
the tracked coordinates only, never by equality: :mod:`.distance` is the compiled comparison
every trial uses, :func:`rmse` its vectorised form for whole arrays (the same formula).

Angles are compared on plain differences unless the attractor says a coordinate is
``angular`` (then differences are wrapped to ``[-pi, pi)``): for a pendulum, ending at
``theta = 2 pi`` after swinging over the top is a *different* equilibrium and must not match.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .distance import angular_mask, distances, wrap

ATTRACTOR_KINDS = ("fixed_point", "limit_cycle")


def wrap_angle(a) -> np.ndarray:
    """Angles wrapped to ``[-pi, pi)``."""
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi


def rmse(a, b, angular=None) -> np.ndarray:
    """Root-mean-square difference over the last axis (broadcasting): the only state
    comparison used anywhere. ``angular`` (bool mask over the last axis, optional) marks
    coordinates whose differences are wrapped to ``[-pi, pi)``."""
    diff = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if angular is not None and np.any(angular):
        diff = np.where(np.asarray(angular, dtype=bool), wrap_angle(diff), diff)
    return np.sqrt(np.mean(diff * diff, axis=-1))


@dataclass
class Attractor:
    """A detected attractor over named ``coordinates``.

    ``states`` is ``(1, k)`` for a fixed point and ``(m, k)`` for a limit cycle: one period
    by phase, ``states[j]`` being the state ``j`` steps after the attractor's phase 0.
    ``angular`` (optional bool mask, ``(k,)``) marks coordinates compared modulo ``2 pi``.
    ``phase_free`` makes :meth:`distance` the distance to the nearest state of the cycle
    (a set distance) instead of the phase-aligned one: for autonomous limit cycles, where
    a disturbance shifts the phase for good.
    """

    kind: str
    coordinates: list[str]
    states: np.ndarray
    period_steps: int = 1
    found_at: float = 0.0
    angular: np.ndarray | None = None
    phase_free: bool = False
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in ATTRACTOR_KINDS:
            raise ValueError(f"attractor kind {self.kind!r} is not one of {list(ATTRACTOR_KINDS)}")
        self.states = np.atleast_2d(np.asarray(self.states, dtype=float))
        if self.states.shape[1] != len(self.coordinates):
            raise ValueError(f"attractor states have {self.states.shape[1]} columns but {len(self.coordinates)} "
                             f"coordinates {self.coordinates}")
        if self.kind == "fixed_point" and self.states.shape[0] != 1:
            raise ValueError(f"a fixed point has one state, got {self.states.shape[0]}")
        if self.kind == "limit_cycle":
            self.period_steps = self.states.shape[0]
        if self.angular is not None:
            self.angular = np.asarray(self.angular, dtype=bool)
            if self.angular.shape != (len(self.coordinates),):
                raise ValueError(f"angular mask must have shape ({len(self.coordinates)},), got {self.angular.shape}")

    @property
    def dim(self) -> int:
        return len(self.coordinates)

    def reference(self, step) -> np.ndarray:
        """Phase-aligned state for integer step(s) counted from the attractor's phase 0:
        ``(k,)`` for a scalar step, ``(len(step), k)`` for an array."""
        idx = np.asarray(step, dtype=np.int64) % self.states.shape[0]
        return self.states[idx]

    def target(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """The arrays the compiled trial loops compare against: states ``(m, k)`` float64,
        the angular mask int64 ``(k,)`` and ``phase_free``."""
        return (np.ascontiguousarray(self.states, dtype=np.float64), angular_mask(self.angular, self.dim),
                bool(self.phase_free and self.states.shape[0] > 1))

    def distance(self, step, x) -> np.ndarray:
        """RMSE between states ``x`` ``(..., k)`` and the attractor at integer ``step`` (a
        scalar or one per state): phase-aligned, or the nearest cycle state when
        ``phase_free`` (:func:`~.distance.distance`)."""
        x = np.asarray(x, dtype=float)
        rows = np.ascontiguousarray(x.reshape(-1, x.shape[-1]))
        phases = np.broadcast_to(np.asarray(step, dtype=np.int64) % self.states.shape[0], x.shape[:-1]).reshape(-1)
        ref, angular, phase_free = self.target()
        out = distances(rows, ref, np.ascontiguousarray(phases), angular, phase_free)
        return out.reshape(x.shape[:-1]) if x.ndim > 1 else out[0]


@njit(cache=True)
def _first_repeat(states, m, eps, angular):
    """First n with rmse(states[n + j], states[n + j + m]) < eps for every j in [0, m), or -1."""
    count, k = states.shape
    run = 0
    for i in range(count - m):
        acc = 0.0
        for j in range(k):
            d = states[i, j] - states[i + m, j]
            if angular[j]:
                d = wrap(d)
            acc += d * d
        if np.sqrt(acc / k) < eps:
            run += 1
            if run >= m:
                return i - m + 1
        else:
            run = 0
    return -1


def find_limit_cycle(states: np.ndarray, period_steps: int, eps: float, angular=None) -> int | None:
    """First index ``n`` with ``rmse(states[n + j], states[n + j + m]) < eps`` for every
    ``j`` in ``[0, m)``: the state repeats after one period, verified over a full period.
    ``states`` is ``(N, k)``; None when no such ``n`` exists (needs ``N >= 2 m``)."""
    states = np.asarray(states, dtype=float)
    m = int(period_steps)
    if m < 1:
        raise ValueError(f"period_steps must be >= 1, got {period_steps}")
    if states.ndim != 2 or states.shape[0] < 2 * m:
        return None
    n = _first_repeat(np.ascontiguousarray(states), m, float(eps), angular_mask(angular, states.shape[1]))
    return None if n < 0 else int(n)


def check_expected(attractor: Attractor, expected, tolerance: float) -> str | None:
    """None when the attractor is within ``tolerance`` (RMSE) of ``expected``, else a warning
    saying both. ``expected`` is a ``(k,)`` state (for a limit cycle compared against the
    cycle's mean state) or a ``(m, k)`` cycle compared phase by phase."""
    if expected is None:
        return None
    expected = np.asarray(expected, dtype=float)
    states = attractor.states
    if expected.shape[-1:] != (attractor.dim,):
        return (f"expected attractor state has {expected.shape[-1] if expected.ndim else 1} values but the "
                f"attractor tracks {attractor.dim} coordinates {attractor.coordinates}")
    if expected.ndim == 1:
        found = states[0] if attractor.kind == "fixed_point" else states.mean(axis=0)
        error = float(rmse(found, expected, attractor.angular))
        what = "state" if attractor.kind == "fixed_point" else "mean state over one period"
    else:
        if expected.shape != states.shape:
            return f"expected cycle has shape {expected.shape}, the attractor {states.shape}"
        found = states
        error = float(np.sqrt(np.mean(rmse(states, expected, attractor.angular) ** 2)))
        what = "cycle"
    if error <= tolerance:
        return None
    fmt = " ".join(np.array2string(np.asarray(found), precision=4, threshold=20).split())
    exp = " ".join(np.array2string(expected, precision=4, threshold=20).split())
    return (f"attractor found is not the expected one: {attractor.kind} {what} {fmt} over "
            f"{attractor.coordinates} differs from expected {exp} by RMSE {error:.4g} > tolerance {tolerance:.4g}")
