"""Attractors of undisturbed systems: how they are detected, stored and compared against.

A system settles onto a *fixed point* (standing still) or a *limit cycle* (a periodic
motion under periodic forcing with period ``T = m * dt``). States are compared by RMSE over
the tracked coordinates only (:func:`rmse`), never by equality.

Angles are compared on plain differences unless the attractor says a coordinate is
``angular`` (then differences are wrapped to ``[-pi, pi)``): for a pendulum, ending at
``theta = 2 pi`` after swinging over the top is a *different* equilibrium and must not match.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0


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

    def distance(self, step, x) -> np.ndarray:
        """RMSE between states ``x`` ``(..., k)`` and the attractor at ``step``
        (phase-aligned; the nearest cycle state when ``phase_free``)."""
        x = np.asarray(x, dtype=float)
        if self.phase_free and self.states.shape[0] > 1:
            return self._set_distance(x)
        return rmse(x, self.reference(step), self.angular)

    def _set_distance(self, x: np.ndarray) -> np.ndarray:
        """Distance to the nearest cycle state: nearest of every ``c``-th state first
        (``c ~ sqrt(m)``), then the exact nearest among the ``2c + 1`` states around it. Exact
        wherever the cycle does not come back within ``c`` states' spacing of itself."""
        m = self.states.shape[0]
        c = max(1, int(np.sqrt(m)))
        if m <= 64:
            return rmse(x[..., None, :], self.states, self.angular).min(axis=-1)
        coarse = rmse(x[..., None, :], self.states[::c], self.angular).argmin(axis=-1) * c
        around = (coarse[..., None] + np.arange(-c, c + 1)) % m
        return rmse(x[..., None, :], self.states[around], self.angular).min(axis=-1)


class FixedPointDetector:
    """Online fixed-point detection while an undisturbed system settles: fed one step at a
    time, it reports True once ``rms(qd)`` and ``rms(qdd)`` stayed below ``eps`` for
    ``window_steps`` consecutive steps. Then ``.state`` is ``q`` at detection and ``.step``
    the index (0-based count of :meth:`update` calls) of the detecting step."""

    def __init__(self, eps: float, window_steps: int):
        if not eps > 0:
            raise ValueError(f"eps must be > 0, got {eps}")
        if window_steps < 1:
            raise ValueError(f"window_steps must be >= 1, got {window_steps}")
        self.eps = float(eps)
        self.window_steps = int(window_steps)
        self.steps = 0
        self.quiet = 0
        self.state: np.ndarray | None = None
        self.step: int | None = None

    @property
    def found(self) -> bool:
        return self.state is not None

    def update(self, q, qd, qdd) -> bool:
        if self.found:
            return True
        step = self.steps
        self.steps += 1
        if _rms(qd) < self.eps and _rms(qdd) < self.eps:
            self.quiet += 1
        else:
            self.quiet = 0
        if self.quiet >= self.window_steps:
            self.state = np.array(q, dtype=float, copy=True)
            self.step = step
            return True
        return False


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
    close = rmse(states[:-m], states[m:], angular) < eps      # close[i]: states[i] ~ states[i + m]
    runs = np.concatenate(([0], np.cumsum(close)))
    window = runs[m:] - runs[:-m]                             # window[n] = sum(close[n : n + m])
    hits = np.flatnonzero(window == m)
    return int(hits[0]) if hits.size else None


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


class ConvergenceMonitor:
    """Online convergence of a batch of trials to an attractor: a trial converges once its
    distance stayed below ``eps`` for ``window_steps`` consecutive steps. ``.converged``
    (bool, batch) and ``.converged_step`` (int, batch, the step that completed the window,
    -1 when not yet)."""

    def __init__(self, attractor: Attractor, eps: float, window_steps: int, batch: int = 1):
        if not eps > 0:
            raise ValueError(f"eps must be > 0, got {eps}")
        if window_steps < 1:
            raise ValueError(f"window_steps must be >= 1, got {window_steps}")
        self.attractor = attractor
        self.eps = float(eps)
        self.window_steps = int(window_steps)
        self.batch = int(batch)
        self.inside = np.zeros(self.batch, dtype=np.int64)     # consecutive steps within eps
        self.converged = np.zeros(self.batch, dtype=bool)
        self.converged_step = np.full(self.batch, -1, dtype=np.int64)
        self.last_distance = np.full(self.batch, np.inf)

    def update(self, step: int, x: np.ndarray, index: np.ndarray | None = None) -> np.ndarray:
        """Feed states ``x`` ``(batch, k)`` at integer ``step`` since phase 0 and return
        ``.converged``. With ``index`` (int array), ``x`` holds only those trials' rows (the
        still-running ones of a batch); the others keep their counts."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        rows = np.arange(self.batch) if index is None else np.asarray(index, dtype=np.int64)
        if x.shape[0] != rows.shape[0]:
            raise ValueError(f"expected {rows.shape[0]} states, got {x.shape[0]}")
        d = self.attractor.distance(step, x)
        d = np.where(np.isfinite(d), d, np.inf)
        self.last_distance[rows] = d
        inside = np.where(d < self.eps, self.inside[rows] + 1, 0)
        self.inside[rows] = inside
        newly = (~self.converged[rows]) & (inside >= self.window_steps)
        self.converged_step[rows[newly]] = step
        self.converged[rows[newly]] = True
        return self.converged
