"""The compiled part of every ODE system: RK4, the trial loop, settling and recording.

Written once. A system contributes two ``@njit`` functions, ``rhs(t, y, p, out)`` (writes
``y'`` into ``out``) and ``predicates(t, y, p) -> int`` (0, or ``j`` for the system's
``j``-th failure reason), with ``p`` its packed constants. Every ``*_impl`` takes them as
its first arguments and is inlined (``inline="always"``) into the small per-system module
:mod:`.compiled` generates, which is what makes the system's loop one compiled function
numba can cache. The decisions inside are the shared ones: :func:`~robustness_ros.core.
dynamics.recovery.decide` per trial step, :mod:`~robustness_ros.core.dynamics.fixed_point`
while settling. Trials of a batch run one after the other, each until it is decided.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...dynamics.distance import distance
from ...dynamics.fixed_point import polished, quiet_steps
from ...dynamics.recovery import FAILED, NAN, RECOVERED, UNDECIDED, decide
from .views import keep_alive, row, stack2, view

BOTH = (0, 1)   # ``tracked`` of a 2-D state compared whole: constant indices keep it in registers


@njit(inline="always")
def rk4(rhs, t, y, dt, p, k1, k2, k3, k4, tmp, out):
    """One classical RK4 step from ``(t, y)`` into ``out``."""
    s = y.shape[0]
    h = 0.5 * dt
    c = dt / 6.0
    if s == 2:          # the common 2-D state, unrolled (same operations, same order)
        rhs(t, y, p, k1)
        tmp[0] = y[0] + h * k1[0]
        tmp[1] = y[1] + h * k1[1]
        rhs(t + h, tmp, p, k2)
        tmp[0] = y[0] + h * k2[0]
        tmp[1] = y[1] + h * k2[1]
        rhs(t + h, tmp, p, k3)
        tmp[0] = y[0] + dt * k3[0]
        tmp[1] = y[1] + dt * k3[1]
        rhs(t + dt, tmp, p, k4)
        out[0] = y[0] + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        out[1] = y[1] + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        return
    rhs(t, y, p, k1)
    for i in range(s):
        tmp[i] = y[i] + h * k1[i]
    rhs(t + h, tmp, p, k2)
    for i in range(s):
        tmp[i] = y[i] + h * k2[i]
    rhs(t + h, tmp, p, k3)
    for i in range(s):
        tmp[i] = y[i] + dt * k3[i]
    rhs(t + dt, tmp, p, k4)
    for i in range(s):
        out[i] = y[i] + c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(inline="always")
def all_finite(y):
    for i in range(y.shape[0]):
        if not np.isfinite(y[i]):
            return False
    return True


@njit(inline="always")
def run_trials_impl(rhs, predicates, y0, p, t0, dt, ref, tracked, angular, phase_free, rule, every, rec):
    """Each trial of ``y0`` ``(n, s)`` from ``t0`` until decided. ``ref`` ``(m, k)`` attractor
    states by phase (step 0 is phase 0), ``rule`` the :class:`RecoveryRule` params. With
    ``every > 0``, ``rec`` ``(n, K, s)`` receives steps 0, every, 2 every, ... and the deciding
    step, up to K rows. Returns codes, deciding steps, last distances and recorded rows.

    A 2-D state (most systems) not recorded runs on work arrays on the stack: nothing else can point
    there, so the compiler keeps them in registers (measured: the loop 1.3x (pendulum) to
    1.6x (mass_spring) faster than on heap rows, whose stores it must assume reach ``p``)."""
    n, s = y0.shape
    codes = np.empty(n, np.int64)
    steps = np.empty(n, np.int64)
    last = np.empty(n, np.float64)
    rows = np.zeros(n, np.int64)
    p, ref, tracked, angular = view(p), view(ref), view(tracked), view(angular)
    # in registers, the step counts as integers (no conversion per step; they are whole numbers)
    rule = (rule[0], int(rule[1]), int(rule[2]), rule[3], int(rule[4]))
    if s == 2 and every == 0:   # (0 as a constant: no recording in the compiled loop)
        y, yn, k1, k2, k3, k4, tmp = stack2(y0), stack2(y0), stack2(y0), stack2(y0), stack2(y0), stack2(y0), \
            stack2(y0)
        if tracked.shape[0] == 2 and tracked[0] == 0 and tracked[1] == 1:  # both states, as constants
            trials_loop(rhs, predicates, y0, p, t0, dt, ref, BOTH, angular, phase_free, rule, 0, rec,
                        y, yn, k1, k2, k3, k4, tmp, codes, steps, last, rows)
        else:
            trials_loop(rhs, predicates, y0, p, t0, dt, ref, tracked, angular, phase_free, rule, 0, rec,
                        y, yn, k1, k2, k3, k4, tmp, codes, steps, last, rows)
    else:
        w = np.empty((8, s))
        y, yn, k1, k2, k3, k4, tmp = row(w, 0), row(w, 1), row(w, 2), row(w, 3), row(w, 4), row(w, 5), row(w, 6)
        trials_loop(rhs, predicates, y0, p, t0, dt, ref, tracked, angular, phase_free, rule, every, rec,
                    y, yn, k1, k2, k3, k4, tmp, codes, steps, last, rows)
        keep_alive(w)
    return codes, steps, last, rows


@njit(inline="always")
def trials_loop(rhs, predicates, y0, p, t0, dt, ref, tracked, angular, phase_free, rule, every, rec,
                y, yn, k1, k2, k3, k4, tmp, codes, steps, last, rows):
    """The trial loop of :func:`run_trials_impl` on the given work arrays."""
    n = y0.shape[0]
    s = y.shape[0]      # the work arrays' size: a constant for stack ones, so every index is one
    cap = rec.shape[1]
    m = ref.shape[0]
    for i in range(n):
        for j in range(s):
            y[j] = y0[i, j]
        inside = 0
        outside = 0
        dist = np.inf
        k = 0
        phase = 0
        r = 0
        while True:
            t = t0 + k * dt
            finite = all_finite(y)
            failure = predicates(t, y, p) if finite else 0
            code, inside, outside, dist = decide(k, y, tracked, finite, failure, ref, phase, angular, phase_free, rule,
                                                 0, inside, outside, dist)
            if every > 0 and k % every == 0 and r < cap:
                rec[i, r, :] = y
                r += 1
            if code != UNDECIDED:
                break
            rk4(rhs, t, y, dt, p, k1, k2, k3, k4, tmp, yn)
            for j in range(s):      # copied, not swapped: a swap would make the stack arrays' addresses vary
                y[j] = yn[j]
            k += 1
            phase += 1
            if phase == m:
                phase = 0
        if every > 0 and k % every != 0 and r < cap:
            rec[i, r, :] = y
            r += 1
        codes[i] = code
        steps[i] = k
        last[i] = dist
        rows[i] = r


@njit(inline="always")
def probe_impl(rhs, predicates, y0, p, t0, dt, ref, tracked, angular, phase_free, marks):
    """Each trial of ``y0`` ``(n, s)`` from ``t0`` for ``marks[-1]`` steps with no recovery
    rule (the attractor check's probes): the largest distance to ``ref`` in each interval
    of steps ``[0, marks[0]], (marks[0], marks[1]], ...``. A non-finite state or a failure
    predicate ends a trial. Returns codes (:data:`RECOVERED`: ran to the end), the last
    step and the peaks ``(n, len(marks))``."""
    n, s = y0.shape
    q = marks.shape[0]
    codes = np.empty(n, np.int64)
    steps = np.empty(n, np.int64)
    peaks = np.zeros((n, q))
    w = np.empty((8, s))
    y, yn, k1, k2, k3, k4, tmp = row(w, 0), row(w, 1), row(w, 2), row(w, 3), row(w, 4), row(w, 5), row(w, 6)
    p, ref, tracked, angular = view(p), view(ref), view(tracked), view(angular)
    m = ref.shape[0]
    end = marks[q - 1]
    for i in range(n):
        for j in range(s):
            y[j] = y0[i, j]
        k = 0
        phase = 0
        j = 0
        code = RECOVERED
        while True:
            if not all_finite(y):
                code = NAN
                break
            failure = predicates(t0 + k * dt, y, p)
            if failure > 0:
                code = FAILED + failure - 1
                break
            while k > marks[j]:
                j += 1
            d = distance(y, tracked, ref, phase, angular, phase_free)
            if not d <= peaks[i, j]:        # a NaN distance counts as infinitely far
                peaks[i, j] = d if np.isfinite(d) else np.inf
            if k >= end:
                break
            rk4(rhs, t0 + k * dt, y, dt, p, k1, k2, k3, k4, tmp, yn)
            y, yn = yn, y
            k += 1
            phase += 1
            if phase == m:
                phase = 0
        codes[i] = code
        steps[i] = k
    keep_alive(w)
    return codes, steps, peaks


@njit(inline="always")
def integrate_impl(rhs, y_init, p, t0, dt, steps):
    """The undisturbed states over ``steps`` steps from ``y_init`` at ``t0``: ``(steps + 1, s)``."""
    s = y_init.shape[0]
    out = np.empty((steps + 1, s))
    w = np.empty((6, s))
    k1, k2, k3, k4, tmp = row(w, 0), row(w, 1), row(w, 2), row(w, 3), row(w, 4)
    p = view(p)
    out[0] = y_init
    for k in range(steps):
        rk4(rhs, t0 + k * dt, out[k], dt, p, k1, k2, k3, k4, tmp, out[k + 1])
    keep_alive(w)
    return out


@njit(inline="always")
def rates_impl(rhs, p, times, states):
    """``y'(times[k], states[k])`` for every row."""
    out = np.empty_like(states)
    for k in range(states.shape[0]):
        rhs(times[k], states[k], p, out[k])
    return out


@njit(inline="always")
def settle_fixed_point_impl(rhs, y_init, p, dt, settle_steps, eps, window):
    """Settle from ``y_init`` at t = 0 onto a fixed point, as :func:`~robustness_ros.core.
    dynamics.loop.settle_fixed_point` does for Python-stepped systems: the rate is ``y'``.
    Returns the settled state and the detecting step (-1: none within ``settle_steps``)."""
    s = y_init.shape[0]
    y = y_init.copy()
    w = np.empty((8, s))
    yn, k1, k2, k3, k4, tmp, f, change = row(w, 0), row(w, 1), row(w, 2), row(w, 3), row(w, 4), row(w, 5), \
        row(w, 6), row(w, 7)
    p = view(p)
    rhs(0.0, y, p, f)
    for j in range(s):
        change[j] = np.inf
    quiet = 0
    found = -1
    for k in range(settle_steps + 1):
        if k > 0:
            rhs(k * dt, y, p, k1)
            for j in range(s):
                change[j] = (k1[j] - f[j]) / dt
                f[j] = k1[j]
        if found < 0:
            quiet = quiet_steps(quiet, f, change, eps)
            if quiet >= window:
                found = k
        if found >= 0 and (k == settle_steps or polished(f, change, eps)):
            break
        if k < settle_steps:
            rk4(rhs, k * dt, y, dt, p, k1, k2, k3, k4, tmp, yn)
            for j in range(s):
                y[j] = yn[j]
    keep_alive(w)
    return y, found


@njit(inline="always")
def settle_section_impl(rhs, y_init, p, dt, settle_steps, eps, sec):
    """Settle an autonomous cycle on the Poincare section ``y[sec] = 0`` crossed upward: done
    once two successive returns (linearly interpolated) agree within ``eps`` (RMSE over the
    state). Returns the state on the last return (an RK4 step of the interpolated fraction
    from the step before it, so it lies on the trajectory), the period, the step of that
    return and whether the cycle settled."""
    s = y_init.shape[0]
    y = y_init.copy()
    w = np.empty((9, s))
    yn, k1, k2, k3, k4, tmp, last, x, on = row(w, 0), row(w, 1), row(w, 2), row(w, 3), row(w, 4), row(w, 5), \
        row(w, 6), row(w, 7), row(w, 8)
    p = view(p)
    have_last = False
    last_t = 0.0
    for k in range(settle_steps):
        rk4(rhs, k * dt, y, dt, p, k1, k2, k3, k4, tmp, yn)
        if y[sec] < 0.0 <= yn[sec]:
            frac = -y[sec] / (yn[sec] - y[sec])
            t_cross = (k + frac) * dt
            acc = 0.0
            for j in range(s):
                x[j] = y[j] + frac * (yn[j] - y[j])
                d = x[j] - last[j]
                acc += d * d
            if have_last and np.sqrt(acc / s) < eps:
                rk4(rhs, k * dt, y, frac * dt, p, k1, k2, k3, k4, tmp, on)
                result = on.copy()
                keep_alive(w)
                return result, t_cross - last_t, k, True
            have_last = True
            last_t = t_cross
            for j in range(s):
                last[j] = x[j]
        for j in range(s):
            y[j] = yn[j]
    result = y.copy()
    keep_alive(w)
    return result, 0.0, settle_steps, False
