"""The compiled per-step decision of a batch of MuJoCo trials over one chunk of rolled-out
states: the legged layer's reads (:mod:`robustness_ros.core.systems.legged.observe`) and the
recovery rule every system uses (:func:`robustness_ros.core.dynamics.recovery.decide`), with
no Python per step.

``states[a, t]`` is trial ``active[a]``'s state after step ``first + t`` (``t = 0`` of the first
call is the disturbed start itself); ``contacts[a, t]`` are its non-foot contact counts from the
collision detection of that step (pybullet's contact manifold lags the same way). A state is
finite when its base is within ``failure.state_limit``, its joints are finite and its clock
reads ``t0 + k dt``: MuJoCo resets a diverged simulation to its initial state and clock (a
trial starts at the settled state's clock, seconds after 0, so a reset never passes for a step).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...dynamics.distance import distance
from ...dynamics.recovery import UNDECIDED, decide
from ..legged.observe import euler_from_quaternion, fall_code, upright_distance, within_limit


@njit(cache=True, inline="always")
def observe_state(s, qpos, qvel, joint_qpos, joint_qvel, out):
    """Fill ``out`` ``(12 + joints)`` with the base (position, roll, pitch, yaw, world linear
    and angular velocity) and the joint positions of state ``s``; return the largest joint speed."""
    qw, qx, qy, qz = s[qpos + 3], s[qpos + 4], s[qpos + 5], s[qpos + 6]
    norm = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw, qx, qy, qz = qw / norm, qx / norm, qy / norm, qz / norm
    roll, pitch, yaw = euler_from_quaternion(qx, qy, qz, qw)
    for i in range(3):
        out[i] = s[qpos + i]
        out[6 + i] = s[qvel + i]
    out[3], out[4], out[5] = roll, pitch, yaw
    wx, wy, wz = s[qvel + 3], s[qvel + 4], s[qvel + 5]       # MuJoCo: the free body's frame
    out[9] = (1 - 2 * (qy * qy + qz * qz)) * wx + 2 * (qx * qy - qw * qz) * wy + 2 * (qx * qz + qw * qy) * wz
    out[10] = 2 * (qx * qy + qw * qz) * wx + (1 - 2 * (qx * qx + qz * qz)) * wy + 2 * (qy * qz - qw * qx) * wz
    out[11] = 2 * (qx * qz - qw * qy) * wx + 2 * (qy * qz + qw * qx) * wy + (1 - 2 * (qx * qx + qy * qy)) * wz
    fastest = 0.0
    for j in range(joint_qpos.shape[0]):
        out[12 + j] = s[joint_qpos[j]]
        fastest = max(fastest, abs(s[joint_qvel[j]]))
    return fastest


@njit(cache=True)
def observe_states(states, qpos, qvel, joint_qpos, joint_qvel):
    """:func:`observe_state` of every row of ``states`` ``(n, size)``: ``(n, 12 + joints)``."""
    out = np.empty((states.shape[0], 12 + joint_qpos.shape[0]))
    for i in range(states.shape[0]):
        observe_state(states[i], qpos, qvel, joint_qpos, joint_qvel, out[i])
    return out


@njit(cache=True)
def decide_chunk(states, contacts, active, first, t0, dt, layout, joint_qpos, joint_qvel, upright, coords, ref3,
                 scale, limits, state_limit, use_contacts, target, angular, phase_free, rule, converge_from,
                 codes, steps, inside, outside, last, last_finite):
    """Decide each active trial over its chunk; the per-trial arrays (``codes`` ... ``last_finite``,
    indexed by trial) carry the rule's counters across chunks and receive the outcome (``codes``
    stays :data:`UNDECIDED` while a trial goes on). ``layout`` = ``(time, qpos, qvel)`` offsets;
    ``upright``: compare :func:`upright_distance` with 0, else the ``coords`` of the observation."""
    obs = np.empty(12 + joint_qpos.shape[0])
    x = np.empty(1 if upright else coords.shape[0])
    tracked = np.arange(x.shape[0])
    time, qpos, qvel = layout[0], layout[1], layout[2]
    for a in range(active.shape[0]):
        i = active[a]
        for t in range(states.shape[1]):
            k = first + t
            s = states[a, t]
            fastest = observe_state(s, qpos, qvel, joint_qpos, joint_qvel, obs)
            finite = within_limit(obs[:12], state_limit) and abs(s[time] - (t0 + k * dt)) < 0.5 * dt
            for j in range(joint_qpos.shape[0]):
                if not (np.isfinite(obs[12 + j]) and np.isfinite(s[joint_qvel[j]])):
                    finite = False
            failure = 0
            if finite:
                touching = False
                if use_contacts:
                    for c in range(contacts.shape[2]):
                        if contacts[a, t, c] > 0:
                            touching = True
                failure = fall_code(obs, touching, limits)
            if upright:
                x[0] = upright_distance(obs, fastest, ref3, scale)
            else:
                for j in range(coords.shape[0]):
                    x[j] = obs[coords[j]]
            if finite:
                last_finite[i] = distance(x, tracked, target, 0, angular, phase_free)
            code, inside[i], outside[i], last[i] = decide(k, x, tracked, finite, failure, target, 0, angular,
                                                          phase_free, rule, converge_from[i], inside[i], outside[i],
                                                          last[i])
            if code != UNDECIDED:
                codes[i] = code
                steps[i] = k
                break
