"""Fixed-point detection and polish while an undisturbed system settles, compiled once for
both families of systems.

At each settling step a system reports the *rate* of its state (an ODE: ``y'``; a pybullet
robot: its generalized velocities) and that rate's change per second (``(rate_k -
rate_{k-1}) / dt``, infinite at the first step). The state is *quiet* when both have an RMS
below ``eps``; a fixed point is found once it stayed quiet for ``window_steps`` consecutive
steps. The system then keeps settling (within ``settle_time``) until both are below
``POLISH * eps``: trials start on the equilibrium itself, not ``eps`` / stiffness away from
it, which would shift a basin boundary.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .distance import rms

POLISH = 1e-4


@njit(cache=True, inline="always")
def quiet_steps(count, rate, change, eps):
    """The count of consecutive quiet steps after this one (0 when it is not quiet)."""
    if rms(rate) < eps and rms(change) < eps:
        return count + 1
    return 0


@njit(cache=True, inline="always")
def polished(rate, change, eps):
    """Settled far enough past detection: rate and change both below ``POLISH * eps``."""
    limit = POLISH * eps
    return rms(rate) < limit and rms(change) < limit


class FixedPointDetector:
    """Detection step by step from Python: :meth:`update` returns True once the state stayed
    quiet for ``window_steps`` updates; then ``.state`` is the state at detection and
    ``.step`` the 0-based index of the detecting update."""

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

    def update(self, state, rate, change) -> bool:
        if self.found:
            return True
        self.quiet = quiet_steps(self.quiet, np.asarray(rate, dtype=float), np.asarray(change, dtype=float), self.eps)
        self.steps += 1
        if self.quiet >= self.window_steps:
            self.state = np.array(state, dtype=float, copy=True)
            self.step = self.steps - 1
            return True
        return False
