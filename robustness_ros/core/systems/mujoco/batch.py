"""Many trials at engine speed: rolled out in chunks of steps, every chunk decided by the
compiled rule (:func:`.kernel.decide_chunk`), decided trials dropped before the next chunk.

The only thing the loop needs from an engine is :class:`BatchEngine`: step ``n`` independent
states ``nstep`` times under given applied forces and return every state and the non-foot
contact counts. :class:`MujocoBatch` does it with ``mujoco.rollout`` (C, optionally threaded,
one ``MjData`` per thread); a GPU engine (MJX, MuJoCo Warp) would do it for thousands of states
per call (docs/engines.md).

Chunks start at fixed steps (multiples of :data:`CHUNK` after the start), whatever else is in
the batch, and every chunk starts the contact solver cold: a trial's states do not depend on
which trials share its batch, so a batch gives exactly the one-by-one results.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
from mujoco import rollout

from ...dynamics.recovery import UNDECIDED
from .kernel import decide_chunk
from .model import FORCES, LeggedModel, StateLayout

CHUNK = 100          # steps per rollout call (0.2 s at dt 0.002)


class BatchEngine(Protocol):
    """What the chunked trial loop needs from an engine."""

    layout: StateLayout

    def step(self, starts: np.ndarray, forcing: np.ndarray | None, nstep: int) -> tuple[np.ndarray, np.ndarray]:
        """States ``(n, nstep, size)`` after each of ``nstep`` steps from ``starts`` ``(n, size)``
        with the applied forces ``forcing`` ``(n, nstep, forcing_size)`` (None: none), and the
        non-foot contact counts ``(n, nstep, c)`` found by each step's collision detection."""

    def contacts(self, states: np.ndarray) -> np.ndarray:
        """Non-foot contact counts ``(n, c)`` of ``states`` themselves."""


class MujocoBatch:
    """:class:`BatchEngine` on ``mujoco.rollout`` for one compiled :class:`LeggedModel`."""

    def __init__(self, robot: LeggedModel, threads: int = 1):
        self.robot = robot
        self.model = robot.model
        self.layout = robot.layout
        self._rollout = rollout.Rollout(nthread=threads if threads > 1 else 0)
        self._datas = [mujoco.MjData(self.model) for _ in range(max(1, threads))]
        self._scratch = mujoco.MjData(self.model)

    def step(self, starts, forcing, nstep):
        spec = FORCES if forcing is not None else mujoco.mjtState.mjSTATE_CTRL   # no forcing: applied forces zeroed
        states, sensors = self._rollout.rollout(self.model, self._datas, np.ascontiguousarray(starts), forcing,
                                                control_spec=spec, nstep=nstep)
        return states, sensors

    def contacts(self, states):
        out = np.empty((len(states), self.model.nsensordata))
        for i, state in enumerate(states):
            self.robot.set_state(state, self._scratch)
            mujoco.mj_forward(self.model, self._scratch)
            out[i] = self._scratch.sensordata
        return out

    def close(self) -> None:
        self._rollout.close()


@dataclass(frozen=True)
class Rule:
    """What :func:`.kernel.decide_chunk` compares against: the clock of a trial's start ``t0``,
    ``upright`` (the upright distance
    with ``ref3`` settled z, roll, pitch and ``scale``) or the ``coords`` of the observation;
    the fall ``limits``, ``state_limit``, whether non-foot contacts fail, the attractor
    ``target`` (``angular``, ``phase_free``) and the recovery rule's ``params``."""

    t0: float
    dt: float
    max_steps: int
    upright: bool
    coords: np.ndarray
    ref3: np.ndarray
    scale: np.ndarray
    limits: np.ndarray
    state_limit: float
    use_contacts: bool
    target: np.ndarray
    angular: np.ndarray
    phase_free: bool
    params: np.ndarray


@dataclass
class Outcome:
    """One decided trial: outcome ``code``, deciding ``steps``, the rule's last distance, the
    distance of the last finite state, and the recorded states with their steps."""

    code: int
    steps: int
    distance: float
    last_finite: float
    rows: np.ndarray | None = None
    row_steps: np.ndarray | None = None


Forcing = Callable[[np.ndarray, int, int], np.ndarray | None]   # (trials, first step, nstep) -> forces or None


def run_trials(engine: BatchEngine, rule: Rule, starts: np.ndarray, forcing: Forcing, converge_from: np.ndarray,
               record_every: int = 0, max_record: int = 0, chunk: int = CHUNK) -> list[Outcome]:
    """Every trial from its disturbed start ``starts[i]`` until the rule decides it; with
    ``record_every`` its states at steps 0, every, 2 every, ... and the deciding step (at
    most ``max_record``)."""
    n = len(starts)
    codes = np.full(n, UNDECIDED, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    inside, outside = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    last, last_finite = np.full(n, np.inf), np.full(n, np.inf)
    converge_from = np.ascontiguousarray(converge_from, dtype=np.int64)
    rows: list[list] = [[] for _ in range(n)] if record_every else []
    layout = engine.layout
    offsets = np.array([layout.time, layout.qpos, layout.qvel], dtype=np.int64)

    def decide(states, contacts, active, first):
        decide_chunk(states, contacts, active, first, rule.t0, rule.dt, offsets, layout.joint_qpos, layout.joint_qvel,
                     rule.upright, rule.coords, rule.ref3, rule.scale, rule.limits, rule.state_limit,
                     rule.use_contacts, rule.target, rule.angular, rule.phase_free, rule.params, converge_from,
                     codes, steps, inside, outside, last, last_finite)
        if record_every:
            _keep(rows, states, active, first, codes, steps, record_every, max_record)

    current = np.array(starts, dtype=float)
    decide(current[:, None], engine.contacts(current)[:, None], np.arange(n), 0)
    k = 0
    while True:
        active = np.flatnonzero(codes == UNDECIDED)
        if not len(active):
            break
        nstep = min(chunk, rule.max_steps - k)
        states, contacts = engine.step(current[active], forcing(active, k, nstep), nstep)
        decide(states, contacts, active, k + 1)
        current[active] = states[:, -1]
        k += nstep
    out = []
    for i in range(n):
        kept = rows[i] if record_every else []
        out.append(Outcome(int(codes[i]), int(steps[i]), float(last[i]), float(last_finite[i]),
                           np.array([r for _, r in kept]) if kept else None,
                           np.array([s for s, _ in kept], dtype=np.int64) if kept else None))
    return out


def _keep(rows, states, active, first, codes, steps, every, cap) -> None:
    """Append each active trial's recorded states of this chunk: every ``every``-th step up to
    the deciding one, which is always kept (``cap`` rows at most)."""
    ks = first + np.arange(states.shape[1])
    for a, i in enumerate(active):
        keep = ks % every == 0
        if codes[i] != UNDECIDED:
            keep = (keep | (ks == steps[i])) & (ks <= steps[i])
        for t in np.flatnonzero(keep):
            if len(rows[i]) < cap:
                rows[i].append((int(ks[t]), states[a, t].copy()))
