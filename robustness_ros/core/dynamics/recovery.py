"""The recovery rule: how a disturbed trial's outcome is decided, step by step.

One rule for every system, compiled once (:func:`decide`): the ODE kernel inlines it in its
loop, the Python trial loop of the pybullet systems (:mod:`.loop`) calls it per step. At step
``k`` (the state after ``k`` steps; ``k = 0`` is the disturbed start):

1. a non-finite state fails with ``"nan"``;
2. else the system's failure predicates: the first that fires fails with its reason;
3. else, from step ``converge_from`` on (the first state after the forcing ended; 0 for a
   disturbance of the start state), the distance to the attractor counts: the trial
   *recovers* at the step that completes ``window_steps`` consecutive steps within ``eps``;
   the optional far rule fails a trial that stayed farther than ``far[0]`` for ``far[1]``
   consecutive steps (``"far_from_attractor"``);
4. else at ``k = max_steps``: ``"timeout"``.

A failure beats convergence at the same step. Outcomes are codes: :data:`RECOVERED`,
:data:`NAN`, :data:`TIMEOUT`, :data:`FAR`, and ``FAILED + j - 1`` for the ``j``-th of the
system's reasons (predicates report ``j >= 1``, 0 when none fired).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .distance import distance

UNDECIDED, RECOVERED, NAN, TIMEOUT, FAR, FAILED = -1, 0, 1, 2, 3, 4
BASE_REASONS = ("", "nan", "timeout", "far_from_attractor")


@dataclass(frozen=True)
class RecoveryRule:
    """The rule's settings: ``eps`` (RMSE), ``window_steps``, ``max_steps`` and the optional
    ``far = (distance, steps)``."""

    eps: float
    window_steps: int
    max_steps: int
    far: tuple[float, int] | None = None

    def __post_init__(self) -> None:
        if not self.eps > 0:
            raise ValueError(f"eps must be > 0, got {self.eps}")
        if self.window_steps < 1:
            raise ValueError(f"window_steps must be >= 1, got {self.window_steps}")
        if self.max_steps < 0:
            raise ValueError(f"max_steps must be >= 0, got {self.max_steps}")
        if self.far is not None and not (self.far[0] > 0 and self.far[1] >= 1):
            raise ValueError(f"far must be (distance > 0, steps >= 1), got {self.far}")

    def params(self) -> np.ndarray:
        """The settings as :func:`decide` reads them: ``[eps, window, max_steps, far distance,
        far steps (0: off)]``."""
        far_distance, far_steps = self.far or (np.inf, 0)
        return np.array([self.eps, self.window_steps, self.max_steps, far_distance, far_steps], dtype=np.float64)


def reason(code: int, reasons) -> str:
    """The reason word of an outcome code (``""`` for recovered); ``reasons`` are the system's."""
    return BASE_REASONS[code] if code < FAILED else reasons[code - FAILED]


@njit(cache=True, inline="always")
def decide(k, y, tracked, finite, failure, ref, phase, angular, phase_free, rule, converge_from, inside, outside,
           last):
    """The rule at step ``k``: ``y`` the state (its ``tracked`` entries are compared with
    ``ref`` row ``phase``), ``finite`` whether it is finite, ``failure`` the predicates' code,
    ``rule`` :meth:`RecoveryRule.params`. ``inside``/``outside`` count consecutive steps within
    ``eps`` / beyond the far distance and ``last`` is the last distance (0, 0 and inf before
    step 0). Returns ``(code, inside, outside, last)``, code :data:`UNDECIDED` to go on."""
    if not finite:
        return NAN, inside, outside, last
    if failure > 0:
        return FAILED + failure - 1, inside, outside, last
    if k >= converge_from:
        d = distance(y, tracked, ref, phase, angular, phase_free)
        if not np.isfinite(d):
            d = np.inf
        last = d
        inside = inside + 1 if d < rule[0] else 0
        if inside >= rule[1]:
            return RECOVERED, inside, outside, last
        if rule[4] > 0:
            outside = outside + 1 if d > rule[3] else 0
            if outside >= rule[4]:
                return FAR, inside, outside, last
    if k >= rule[2]:
        return TIMEOUT, inside, outside, last
    return UNDECIDED, inside, outside, last
