"""The trial machinery shared by the pybullet systems: settle onto the attractor once,
save that world, and run every trial from a restore of it until its outcome is decided.

A subclass says what its world is, how to step it, read it (tracked coordinates, failure
predicates) and disturb it (the hooks at the end); this class implements the System protocol
on top: ``set_parameters`` re-settles when a parameter changed, ``run_trial`` restores,
applies the disturbance and runs the shared trial loop
(:func:`robustness_ros.core.dynamics.loop.run_until_decided`): the recovery rule every system
uses, with the window counted from the first state after the forcing ended. Settling is the
shared fixed-point detection and polish (:func:`~robustness_ros.core.dynamics.loop.
settle_fixed_point`) on the generalized velocities.
"""

from __future__ import annotations

import time

import numpy as np

from ...dynamics.attractors import Attractor
from ...dynamics.loop import run_until_decided, settle_fixed_point
from ...dynamics.probes import probe_marks, probe_result, probe_stepped
from ...dynamics.recovery import RECOVERED, reason
from ...model.experiment import Experiment
from ...model.system import Trajectory, TrialResult
from ..disturbances import Disturbance
from ..settled import SettledSystem, SettleError
from .world import BulletWorld

__all__ = ["BulletSystem", "SettleError"]


class BulletSystem(SettledSystem):
    """Base class of the pybullet systems (implements :class:`~robustness_ros.core.system.System`)."""

    def __init__(self, experiment: Experiment):
        super().__init__(experiment)
        self._state_id: int | None = None
        self.world = BulletWorld(self.dt, gravity=self.gravity)
        try:
            self.build_world()
            self.check_coordinates()
            self.bind_coordinates()
        except Exception:
            self.world.close()
            raise
        self.set_parameters(experiment.design())

    # ---- System protocol ------------------------------------------------------------

    @property
    def is_settled(self) -> bool:
        return self._state_id is not None

    def run_trial(self, disturbance, record: bool = False) -> TrialResult:
        wall0 = time.perf_counter()
        plan = self._disturbed_start(disturbance)
        rows: list = []

        def keep(step: int) -> None:
            if len(rows) < self.max_record:
                self._record(rows, step * self.dt)

        trial = _Trial(self, plan)
        target, rule = self.recovery()
        decision = run_until_decided(trial, rule, target, converge_from=plan.forcing_steps,
                                     record=keep if record else None, record_every=self.decimation)
        recovered = decision.code == RECOVERED
        distance = decision.distance
        if not np.isfinite(distance):   # decided before the distance counted (a fall during the forcing)
            distance = float(target.distance(0, trial.last_finite)) if trial.last_finite is not None else distance
        return TrialResult(recovered=recovered, reason=reason(decision.code, self.reasons),
                           sim_duration=decision.steps * self.dt, wall_duration=time.perf_counter() - wall0,
                           trajectory=self.trajectory(rows) if record else None,
                           info={"distance": distance, "converged_step": decision.steps if recovered else -1})

    def probe(self, disturbances: np.ndarray, times) -> list[TrialResult]:
        """Probe trials (:mod:`~robustness_ros.core.dynamics.probes`) of ``disturbances``
        ``(n, d)``: the peak distance to the recovery target per interval, ``times`` counted
        from the end of the disturbance's forcing (from its start when it has none)."""
        marks = probe_marks(times, self.dt)
        target, _ = self.recovery()
        out = []
        for disturbance in np.atleast_2d(np.asarray(disturbances, dtype=float)):
            wall0 = time.perf_counter()
            plan = self._disturbed_start(disturbance)
            after = marks + plan.forcing_steps
            code, steps, peaks = probe_stepped(_Trial(self, plan), target, after, plan.forcing_steps)
            out.append(probe_result(code, steps, peaks, after, self.dt, self.reasons, time.perf_counter() - wall0))
        return out

    def _disturbed_start(self, disturbance) -> Disturbance:
        """Restore the settled world and apply ``disturbance``'s initial part; its plan."""
        vector = self.space.vector(disturbance)
        self.world.restore(self._state_id)
        plan = Disturbance.from_vector(self.space, vector, self.settings, self.dt)
        self.apply_disturbance(plan)
        return plan

    def trial_state(self) -> np.ndarray:
        """What the trial loop compares with :meth:`recovery`'s target (also reads what
        :meth:`finite` and :meth:`predicates` need)."""
        return self.tracked_state()

    # ---- settling -------------------------------------------------------------------

    def settle(self) -> Attractor:
        """Run the undisturbed system from its initial pose until the generalized velocities
        show a fixed point (then polished), and save that world as the start of every trial.
        ``warnings`` says (for this design only) if it is not the expected attractor."""
        if self._state_id is not None:
            self.world.discard(self._state_id)
            self._state_id = None
        self.reset_initial()
        steps = self.settle_steps

        def advance(step: int) -> None:
            self.before_step(None, 0)
            self.world.step()

        found = settle_fixed_point(self.velocities, advance, self.dt, self.eps, self.window_steps, steps)
        if found is None:
            raise self.settle_failed(self.tracked_state())
        self._state_id = self.world.save()
        return self.settled(found, self.tracked_state())

    # ---- helpers for subclasses -----------------------------------------------------

    def _record(self, rows: list, t: float) -> None:
        """One recorded step: :meth:`record_row` plus the world poses of the link frames."""
        rows.append((*self.record_row(t), self.robot.frames.world_poses()))

    def trajectory(self, rows: list) -> Trajectory:
        t, pos, vel, pose, effort, links = (np.array(col) for col in zip(*rows, strict=True))
        frames = self.robot.frames
        return self.make_trajectory(t, pos, vel, pose, effort, links, frames.links, frames.parents)

    def close(self) -> None:
        self.world.close()

    # ---- hooks ----------------------------------------------------------------------

    def build_world(self) -> None:
        """Load bodies once (called from the constructor)."""
        raise NotImplementedError

    def bind_coordinates(self) -> None:
        """Prepare :meth:`tracked` for the validated :attr:`coordinates`."""

    def reset_initial(self) -> None:
        """Put the world into its undisturbed initial state before settling."""
        raise NotImplementedError

    def tracked_state(self) -> np.ndarray:
        """The tracked coordinates now, in :attr:`coordinates` order (float64)."""
        raise NotImplementedError

    def velocities(self) -> np.ndarray:
        """Generalized velocities now (for fixed-point detection)."""
        raise NotImplementedError

    def finite(self) -> bool:
        """The state read by the last :meth:`tracked_state` is finite (and not blown up)."""
        raise NotImplementedError

    def predicates(self) -> int:
        """0, or ``j`` when the ``j``-th of :attr:`reasons` fires now (after :meth:`tracked_state`)."""
        raise NotImplementedError

    def apply_disturbance(self, plan: Disturbance) -> None:
        """Apply the initial-state part of a disturbance right after the restore."""

    def before_step(self, plan: Disturbance | None, step: int) -> None:
        """Per-step control and forcing before step ``step`` (0-based) of a trial; ``plan``
        is None while settling. Forcing that persists in the world (gravity, extra torques)
        must be undone at ``step == plan.forcing_steps``."""

    def record_row(self, t: float) -> tuple:
        """(t, joint positions, joint velocities, base pose or [], joint efforts) now."""
        raise NotImplementedError


class _Trial:
    """One trial of a :class:`BulletSystem` as the shared loop steps it (:class:`~robustness_ros.
    core.dynamics.loop.Stepped`)."""

    def __init__(self, system: BulletSystem, plan: Disturbance):
        self.system = system
        self.plan = plan
        self.last_finite: np.ndarray | None = None   # the last finite observation (a distance for every trial)

    def observe(self) -> tuple[np.ndarray, bool, int]:
        s = self.system
        x = s.trial_state()
        finite = s.finite()
        if finite:
            self.last_finite = x
        return x, finite, s.predicates() if finite else 0

    def advance(self, step: int) -> None:
        self.system.before_step(self.plan, step)
        self.system.world.step()
