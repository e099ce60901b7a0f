"""The trial loop and the settling loop of systems stepped from Python (the pybullet ones).

A simulator supplies only how to step, how to read its state and how a disturbance was
applied (the :class:`Stepped` protocol); the decisions are the compiled rule of
:mod:`.recovery` and the detector of :mod:`.fixed_point`, the same code the compiled ODE
kernel runs. Both loops observe step ``k`` (``k = 0`` before any step), decide, then advance.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .attractors import Attractor
from .fixed_point import polished, quiet_steps
from .recovery import UNDECIDED, RecoveryRule, decide


class Stepped(Protocol):
    """What the loops need from a simulator."""

    def observe(self) -> tuple[np.ndarray, bool, int]:
        """The tracked coordinates now (float64 ``(k,)``), whether the state is finite, and
        the failure predicates' code (0: none fired; only read when finite)."""

    def advance(self, step: int) -> None:
        """Step from step ``step`` to ``step + 1`` (forcing and control included)."""


@dataclass(frozen=True)
class Decision:
    """A decided trial: outcome code, the deciding step and the last distance to the attractor."""

    code: int
    steps: int
    distance: float


def run_until_decided(sim: Stepped, rule: RecoveryRule, attractor: Attractor, converge_from: int = 0,
                      record: Callable[[int], None] | None = None, record_every: int = 1) -> Decision:
    """Run one trial from its disturbed start until :func:`~.recovery.decide` decides it.
    With ``record``, ``record(k)`` is called at step 0, every ``record_every``-th step and at
    the deciding step."""
    ref, angular, phase_free = attractor.target()
    tracked = np.arange(attractor.dim)
    params = rule.params()
    inside, outside, last = 0, 0, np.inf
    m = ref.shape[0]
    k = phase = 0
    while True:
        x, finite, failure = sim.observe()
        code, inside, outside, last = decide(k, x, tracked, finite, failure, ref, phase, angular, phase_free, params,
                                             converge_from, inside, outside, last)
        if record is not None and k % record_every == 0:
            record(k)
        if code != UNDECIDED:
            break
        sim.advance(k)
        k += 1
        phase = phase + 1 if phase + 1 < m else 0
    if record is not None and k % record_every:
        record(k)                      # the deciding state is always recorded
    return Decision(int(code), k, float(last))


def settle_fixed_point(rate: Callable[[], np.ndarray], advance: Callable[[int], None], dt: float, eps: float,
                       window_steps: int, settle_steps: int) -> int | None:
    """Step an undisturbed simulator until :mod:`.fixed_point` finds a fixed point, then
    until it is polished (both within ``settle_steps``). ``rate()`` reads the state's rate
    now. Returns the detecting step, or None when no fixed point was found."""
    r = rate()
    change = np.full_like(r, np.inf)
    quiet = 0
    found = None
    for k in range(settle_steps + 1):
        if k:
            r_new = rate()
            change = (r_new - r) / dt
            r = r_new
        if found is None:
            quiet = quiet_steps(quiet, r, change, eps)
            if quiet >= window_steps:
                found = k
        if found is not None and (k == settle_steps or polished(r, change, eps)):
            return found
        if k < settle_steps:
            advance(k)
    return None
