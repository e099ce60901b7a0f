"""Fixed-step vectorised integration of ``y' = f(t, y)`` over a batch of states.

Every trial of a batch shares ``t`` (they start together from the attractor's phase 0), so
``f(t, y)`` takes a scalar ``t`` and states ``y`` of shape ``(n, s)``; one call advances all
``n`` trials, which is what makes batches fast in numpy.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Rhs = Callable[[float, np.ndarray], np.ndarray]


def rk4_step(f: Rhs, t: float, y: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge-Kutta step of size ``dt`` from ``(t, y)``, ``y`` ``(n, s)``."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * dt, y + (0.5 * dt) * k1)
    k3 = f(t + 0.5 * dt, y + (0.5 * dt) * k2)
    k4 = f(t + dt, y + dt * k3)
    return y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate(f: Rhs, t0: float, y0: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """States after 0..steps RK4 steps: ``(steps + 1, n, s)``."""
    y = np.array(y0, dtype=float)
    out = np.empty((steps + 1,) + y.shape)
    out[0] = y
    for k in range(steps):
        y = rk4_step(f, t0 + k * dt, y, dt)
        out[k + 1] = y
    return out
