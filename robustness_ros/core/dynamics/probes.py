"""Probe trials: how small disturbances evolve, for the attractor check's contraction test.

A probe is a disturbed trial with no recovery rule: it runs for a fixed horizon (or until a
failure predicate fires or the state stops being finite) and reports the largest distance to
the attractor in each interval between successive probe times ``0 < t_1 < ... < t_q``:
``[0, t_1], (t_1, t_2], ...``. Whether those peaks shrink is decided by the check
(:mod:`robustness_ros.core.minrad.attractor_check`); a system only measures them. The ODE
kernel measures them in compiled code (``probe_impl``); systems stepped from Python use
:func:`probe_stepped` with the same :class:`~.loop.Stepped` they run trials with.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..model.system import TrialResult
from .attractors import Attractor
from .distance import distance
from .loop import Stepped
from .recovery import FAILED, NAN, RECOVERED, reason


def probe_marks(times: Sequence[float], dt: float) -> np.ndarray:
    """The probe times as whole steps of ``dt`` (int64), checked strictly increasing from >= 1."""
    marks = np.asarray([int(round(float(t) / dt)) for t in times], dtype=np.int64)
    if marks.size == 0 or marks[0] < 1 or np.any(np.diff(marks) < 1):
        raise ValueError(f"probe times must be increasing and at least one step ({dt} s) apart, got {list(times)}")
    return marks


def probe_result(code: int, steps: int, peaks, marks: np.ndarray, dt: float, reasons, wall: float,
                 **info) -> TrialResult:
    """A probe as a :class:`TrialResult`: ``recovered`` means it ran to the horizon without a
    failure (not that it contracted); ``info["peaks"]`` the peak distance per interval and
    ``info["probe_times"]`` the intervals' ends in seconds."""
    return TrialResult(int(code) == RECOVERED, reason(int(code), reasons), int(steps) * dt, wall, None,
                       {"peaks": [float(v) for v in peaks], "probe_times": [float(m * dt) for m in marks], **info})


def probe_stepped(sim: Stepped, attractor: Attractor, marks: np.ndarray, converge_from: int = 0
                  ) -> tuple[int, int, np.ndarray]:
    """Run one probe of a Python-stepped simulator from its disturbed start to step
    ``marks[-1]`` (distances count from step ``converge_from``, the first state after the
    forcing ended: a caller shifts ``marks`` by it). Returns the code, the last step and the
    peak distance per interval."""
    ref, angular, phase_free = attractor.target()
    tracked = np.arange(attractor.dim)
    m = ref.shape[0]
    peaks = np.zeros(len(marks))
    interval = 0
    for k in range(int(marks[-1]) + 1):
        x, finite, failure = sim.observe()
        if not finite:
            return NAN, k, peaks
        if failure > 0:
            return FAILED + failure - 1, k, peaks
        while k > marks[interval]:
            interval += 1
        if k >= converge_from:
            d = distance(x, tracked, ref, k % m, angular, phase_free)
            peaks[interval] = max(peaks[interval], d if np.isfinite(d) else np.inf)
        if k < marks[-1]:
            sim.advance(k)
    return RECOVERED, int(marks[-1]), peaks
