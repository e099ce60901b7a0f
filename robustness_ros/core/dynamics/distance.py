"""Distances to an attractor, compiled once for both families of systems.

A state is compared with an attractor by RMSE over the tracked coordinates, never by
equality; ``angular`` coordinates (a mask, int64) are compared on differences wrapped to
``[-pi, pi)``. The reference is phase-aligned (row ``phase`` of the attractor's states,
``phase`` = steps since the attractor's phase 0, modulo its period), or, for a phase-free
(autonomous) cycle, the nearest cycle state: a disturbance shifts an autonomous cycle's phase
for good, so only the distance to the set counts.

These functions are called per step by the compiled ODE kernel (inlined there), by the
Python trial loop of the pybullet systems and by :meth:`Attractor.distance`, so every
distance anywhere is this code.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def wrap(d):
    """An angle difference wrapped to ``[-pi, pi)``."""
    return (d + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True, inline="always")
def rms(x):
    """Root mean square of a 1-D array (0 for an empty one)."""
    n = x.shape[0]
    if n == 0:
        return 0.0
    acc = 0.0
    for i in range(n):
        acc += x[i] * x[i]
    return np.sqrt(acc / n)


@njit(cache=True, inline="always")
def rmse_to_row(y, tracked, ref, r, angular):
    """RMSE between ``y[tracked]`` and ``ref[r]`` (``tracked``: an int array or tuple)."""
    k = len(tracked)
    if k == 2 and not angular[0] and not angular[1]:     # the common case, unrolled (same sums)
        a = y[tracked[0]] - ref[r, 0]
        b = y[tracked[1]] - ref[r, 1]
        return np.sqrt((a * a + b * b) / 2)
    acc = 0.0
    for j in range(k):
        d = y[tracked[j]] - ref[r, j]
        if angular[j]:
            d = wrap(d)
        acc += d * d
    return np.sqrt(acc / k)


@njit(cache=True, inline="always")
def set_distance(y, tracked, ref, angular):
    """Distance of ``y[tracked]`` to the nearest row of ``ref``: exactly for ``m <= 64``, else
    the nearest of every ``c``-th row (``c = int(sqrt(m))``, first minimum wins) and then the
    exact nearest of the ``2c + 1`` rows around it; exact wherever the cycle does not come back
    within ``c`` rows' spacing of itself. Inlined: the kernel's state stays in registers."""
    m = ref.shape[0]
    best = np.inf
    if m <= 64:
        for r in range(m):
            d = rmse_to_row(y, tracked, ref, r, angular)
            if d < best:
                best = d
        return best
    c = max(1, int(np.sqrt(m)))
    arg = 0
    for r in range(0, m, c):
        d = rmse_to_row(y, tracked, ref, r, angular)
        if d < best:
            best = d
            arg = r
    best = np.inf
    for o in range(-c, c + 1):
        d = rmse_to_row(y, tracked, ref, (arg + o) % m, angular)
        if d < best:
            best = d
    return best


@njit(cache=True, inline="always")
def distance(y, tracked, ref, phase, angular, phase_free):
    """Distance of state ``y`` to the attractor ``ref`` (``(m, k)`` states by phase):
    phase-aligned (row ``phase``), or for a phase-free cycle (``m > 1``) :func:`set_distance`."""
    if not phase_free or ref.shape[0] == 1:
        return rmse_to_row(y, tracked, ref, phase, angular)
    return set_distance(y, tracked, ref, angular)


@njit(cache=True)
def distances(x, ref, phases, angular, phase_free):
    """:func:`distance` of every row of ``x`` ``(n, k)`` (the tracked coordinates already),
    ``phases`` ``(n,)`` int64."""
    n, k = x.shape
    tracked = np.arange(k)
    out = np.empty(n)
    for i in range(n):
        out[i] = distance(x[i], tracked, ref, phases[i], angular, phase_free)
    return out


def angular_mask(angular, k: int) -> np.ndarray:
    """An angular mask as the compiled functions take it: int64 ``(k,)`` (zeros for None)."""
    if angular is None:
        return np.zeros(k, dtype=np.int64)
    mask = np.ascontiguousarray(np.asarray(angular, dtype=bool), dtype=np.int64)
    if mask.shape != (k,):
        raise ValueError(f"angular mask must have shape ({k},), got {mask.shape}")
    return mask
