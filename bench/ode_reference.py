"""Minimal reference kernels for bench_ode.py: each ODE system's equations, RK4 and recovery
rule written as one plain numba loop, with no system abstraction.

They are the limit the package's compiled loop is measured against: same equations in the
same floating-point order, same dt, horizon and rule (non-finite -> nan, predicates in the
system's order, RMSE to the attractor < eps for the window -> recovered, t_max -> timeout;
phase-aligned for driven cycles, the same coarse-then-fine set distance for van der Pol), so
outcomes and deciding steps must be identical. Codes as the package's: 0 recovered, 1 nan,
2 timeout, 4 + j the (j + 1)-th failure reason.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _settled(inside, d, eps):
    return inside + 1 if d < eps else 0


@njit(cache=True)
def pendulum(y0, c, g, inertia, amplitude, w, t0, dt, max_steps, ref, eps, window, max_angle):
    """Pendulum and forced pendulum (``amplitude`` 0: unforced); ``ref`` (m, 2) by phase."""
    n, m = y0.shape[0], ref.shape[0]
    codes, steps = np.empty(n, np.int64), np.empty(n, np.int64)
    h, q = 0.5 * dt, dt / 6.0
    for i in range(n):
        th, om = y0[i, 0], y0[i, 1]
        inside = k = ph = 0
        while True:
            t = t0 + k * dt
            if not (np.isfinite(th) and np.isfinite(om)):
                code = 1
            elif abs(th) > max_angle:
                code = 4
            else:
                a, b = th - ref[ph, 0], om - ref[ph, 1]
                inside = _settled(inside, np.sqrt((a * a + b * b) / 2.0), eps)
                code = 0 if inside >= window else (2 if k >= max_steps else -1)
            if code >= 0:
                break
            k1a = om
            k1b = -c * om - g * np.sin(th)
            if amplitude != 0.0:
                k1b = k1b + amplitude * np.cos(w * t) / inertia
            k2a = om + h * k1b
            k2b = -c * k2a - g * np.sin(th + h * k1a)
            if amplitude != 0.0:
                k2b = k2b + amplitude * np.cos(w * (t + h)) / inertia
            k3a = om + h * k2b
            k3b = -c * k3a - g * np.sin(th + h * k2a)
            if amplitude != 0.0:
                k3b = k3b + amplitude * np.cos(w * (t + h)) / inertia
            k4a = om + dt * k3b
            k4b = -c * k4a - g * np.sin(th + dt * k3a)
            if amplitude != 0.0:
                k4b = k4b + amplitude * np.cos(w * (t + dt)) / inertia
            th = th + q * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
            om = om + q * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
            k += 1
            ph = ph + 1 if ph + 1 < m else 0
        codes[i], steps[i] = code, k
    return codes, steps


@njit(cache=True)
def mass_spring(y0, k_m, c_m, inv_a2, a, divergence, dt, max_steps, x_ref, v_ref, eps, window):
    n = y0.shape[0]
    codes, steps = np.empty(n, np.int64), np.empty(n, np.int64)
    h, q = 0.5 * dt, dt / 6.0
    for i in range(n):
        x, v = y0[i, 0], y0[i, 1]
        inside = k = 0
        while True:
            if not (np.isfinite(x) and np.isfinite(v)):
                code = 1
            elif abs(x) > a and x * v >= 0:
                code = 4
            elif abs(x) > divergence:
                code = 5
            else:
                e, f = x - x_ref, v - v_ref
                inside = _settled(inside, np.sqrt((e * e + f * f) / 2.0), eps)
                code = 0 if inside >= window else (2 if k >= max_steps else -1)
            if code >= 0:
                break
            k1a, k1b = v, -c_m * v - k_m * x * (1.0 - x * x * inv_a2)
            x2, v2 = x + h * k1a, v + h * k1b
            k2a, k2b = v2, -c_m * v2 - k_m * x2 * (1.0 - x2 * x2 * inv_a2)
            x3, v3 = x + h * k2a, v + h * k2b
            k3a, k3b = v3, -c_m * v3 - k_m * x3 * (1.0 - x3 * x3 * inv_a2)
            x4, v4 = x + dt * k3a, v + dt * k3b
            k4a, k4b = v4, -c_m * v4 - k_m * x4 * (1.0 - x4 * x4 * inv_a2)
            x = x + q * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
            v = v + q * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
            k += 1
        codes[i], steps[i] = code, k
    return codes, steps


@njit(cache=True)
def _set_distance(x, v, ref):
    """The package's phase-free distance: nearest of every c-th row, then of the 2c + 1 around it."""
    m = ref.shape[0]
    best, arg = np.inf, 0
    if m <= 64:
        for r in range(m):
            a, b = x - ref[r, 0], v - ref[r, 1]
            best = min(best, np.sqrt((a * a + b * b) / 2.0))
        return best
    c = max(1, int(np.sqrt(m)))
    for r in range(0, m, c):
        a, b = x - ref[r, 0], v - ref[r, 1]
        d = np.sqrt((a * a + b * b) / 2.0)
        if d < best:
            best, arg = d, r
    best = np.inf
    for o in range(-c, c + 1):
        r = (arg + o) % m
        a, b = x - ref[r, 0], v - ref[r, 1]
        best = min(best, np.sqrt((a * a + b * b) / 2.0))
    return best


@njit(cache=True)
def van_der_pol(y0, mu, divergence, max_position, dt, max_steps, ref, eps, window):
    n = y0.shape[0]
    codes, steps = np.empty(n, np.int64), np.empty(n, np.int64)
    h, q = 0.5 * dt, dt / 6.0
    for i in range(n):
        x, v = y0[i, 0], y0[i, 1]
        inside = k = 0
        while True:
            if not (np.isfinite(x) and np.isfinite(v)):
                code = 1
            elif max(abs(x), abs(v)) > divergence:
                code = 4
            elif abs(x) > max_position:
                code = 5
            else:
                inside = _settled(inside, _set_distance(x, v, ref), eps)
                code = 0 if inside >= window else (2 if k >= max_steps else -1)
            if code >= 0:
                break
            k1a, k1b = v, mu * (1.0 - x * x) * v - x
            x2, v2 = x + h * k1a, v + h * k1b
            k2a, k2b = v2, mu * (1.0 - x2 * x2) * v2 - x2
            x3, v3 = x + h * k2a, v + h * k2b
            k3a, k3b = v3, mu * (1.0 - x3 * x3) * v3 - x3
            x4, v4 = x + dt * k3a, v + dt * k3b
            k4a, k4b = v4, mu * (1.0 - x4 * x4) * v4 - x4
            x = x + q * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
            v = v + q * (k1b + 2.0 * k2b + 2.0 * k3b + k4b)
            k += 1
        codes[i], steps[i] = code, k
    return codes, steps


@njit(cache=True)
def _ellipsoid_rhs(y, inv_a2, out):
    s = 0.0
    for j in range(y.shape[0]):
        s += y[j] * y[j] * inv_a2[j]
    g = 1.0 - s
    for j in range(y.shape[0]):
        out[j] = -y[j] * g


@njit(cache=True)
def ellipsoid(y0, inv_a2, divergence, dt, max_steps, x_ref, eps, window):
    n, d = y0.shape
    codes, steps = np.empty(n, np.int64), np.empty(n, np.int64)
    y, tmp, k1, k2, k3, k4 = np.empty(d), np.empty(d), np.empty(d), np.empty(d), np.empty(d), np.empty(d)
    h, q = 0.5 * dt, dt / 6.0
    for i in range(n):
        for j in range(d):
            y[j] = y0[i, j]
        inside = k = 0
        while True:
            s = acc = 0.0
            finite = True
            for j in range(d):
                finite = finite and np.isfinite(y[j])
                s += y[j] * y[j] * inv_a2[j]
                e = y[j] - x_ref[j]
                acc += e * e
            if not finite:
                code = 1
            elif s > divergence:
                code = 4
            else:
                inside = _settled(inside, np.sqrt(acc / d), eps)
                code = 0 if inside >= window else (2 if k >= max_steps else -1)
            if code >= 0:
                break
            _ellipsoid_rhs(y, inv_a2, k1)
            for j in range(d):
                tmp[j] = y[j] + h * k1[j]
            _ellipsoid_rhs(tmp, inv_a2, k2)
            for j in range(d):
                tmp[j] = y[j] + h * k2[j]
            _ellipsoid_rhs(tmp, inv_a2, k3)
            for j in range(d):
                tmp[j] = y[j] + dt * k3[j]
            _ellipsoid_rhs(tmp, inv_a2, k4)
            for j in range(d):
                y[j] = y[j] + q * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            k += 1
        codes[i], steps[i] = code, k
    return codes, steps


@njit(cache=True)
def _cloth_rhs(t, y, out, cols, si, sj, rest, bar_x, mass, stiffness, spring_damping, drag, gravity, amplitude, w,
               vertical):
    nf = y.shape[0] // 2
    dx, vx = amplitude * np.sin(w * t), amplitude * w * np.cos(w * t)
    dz, vz = vertical * np.sin(w * t), vertical * w * np.cos(w * t)
    for k in range(nf):
        out[k] = y[nf + k]
        out[nf + k] = 0.0
    for s in range(si.shape[0]):
        i, bj = si[s], 3 * (sj[s] - cols)
        if i < cols:
            d0, d1, d2 = y[bj] - (bar_x[i] + dx), y[bj + 1] - 0.0, y[bj + 2] - dz
            r0, r1, r2 = y[nf + bj] - vx, y[nf + bj + 1], y[nf + bj + 2] - vz
        else:
            bi = 3 * (i - cols)
            d0, d1, d2 = y[bj] - y[bi], y[bj + 1] - y[bi + 1], y[bj + 2] - y[bi + 2]
            r0, r1, r2 = y[nf + bj] - y[nf + bi], y[nf + bj + 1] - y[nf + bi + 1], y[nf + bj + 2] - y[nf + bi + 2]
        length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / length, d1 / length, d2 / length
        tension = stiffness * (length - rest[s]) + spring_damping * (r0 * u0 + r1 * u1 + r2 * u2)
        if i >= cols:
            b = nf + 3 * (i - cols)
            out[b] += tension * u0
            out[b + 1] += tension * u1
            out[b + 2] += tension * u2
        out[nf + bj] -= tension * u0
        out[nf + bj + 1] -= tension * u1
        out[nf + bj + 2] -= tension * u2
    c = drag / mass
    for k in range(nf):
        out[nf + k] = out[nf + k] / mass - c * y[nf + k]
    for k in range(nf // 3):
        out[nf + 3 * k + 2] -= gravity


@njit(cache=True)
def cloth(y0, t0, dt, max_steps, ref, tracked, eps, window, cols, si, sj, rest, bar_x, constants, flip, strain):
    """constants = (node mass, stiffness, spring damping, drag, gravity, drive amplitude x, drive w,
    drive amplitude z, side: +1 hanging, -1 upright)."""
    n, s = y0.shape
    m, kt = ref.shape
    mass, stiffness, spring_damping, drag, gravity, amplitude, w, vertical, side = constants
    codes, steps = np.empty(n, np.int64), np.empty(n, np.int64)
    y, tmp, k1, k2, k3, k4 = np.empty(s), np.empty(s), np.empty(s), np.empty(s), np.empty(s), np.empty(s)
    free = s // 6
    h, q = 0.5 * dt, dt / 6.0
    for i in range(n):
        for j in range(s):
            y[j] = y0[i, j]
        inside = k = ph = 0
        while True:
            t = t0 + k * dt
            code = -1
            for j in range(s):
                if not np.isfinite(y[j]):
                    code = 1
            if code < 0:
                dz = vertical * np.sin(w * t)
                for node in range(free - cols, free):
                    if side * (y[3 * node + 2] - dz) > flip:
                        code = 4
                        break
            if code < 0:
                dx = amplitude * np.sin(w * t)
                for sp in range(si.shape[0]):
                    a, bj = si[sp], 3 * (sj[sp] - cols)
                    acc = 0.0
                    for ax in range(3):
                        bar = bar_x[a] + dx if ax == 0 else (dz if ax == 2 else 0.0)
                        pa = bar if a < cols else y[3 * (a - cols) + ax]
                        e = y[bj + ax] - pa
                        acc += e * e
                    if abs(np.sqrt(acc) / rest[sp] - 1.0) > strain:
                        code = 5
                        break
            if code < 0:
                acc = 0.0
                for j in range(kt):
                    e = y[tracked[j]] - ref[ph, j]
                    acc += e * e
                inside = _settled(inside, np.sqrt(acc / kt), eps)
                code = 0 if inside >= window else (2 if k >= max_steps else -1)
            if code >= 0:
                break
            args = (cols, si, sj, rest, bar_x, mass, stiffness, spring_damping, drag, gravity, amplitude, w, vertical)
            _cloth_rhs(t, y, k1, *args)
            for j in range(s):
                tmp[j] = y[j] + h * k1[j]
            _cloth_rhs(t + h, tmp, k2, *args)
            for j in range(s):
                tmp[j] = y[j] + h * k2[j]
            _cloth_rhs(t + h, tmp, k3, *args)
            for j in range(s):
                tmp[j] = y[j] + dt * k3[j]
            _cloth_rhs(t + dt, tmp, k4, *args)
            for j in range(s):
                y[j] = y[j] + q * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            k += 1
            ph = ph + 1 if ph + 1 < m else 0
        codes[i], steps[i] = code, k
    return codes, steps
