"""The Laikago quadruped standing under PD joint torques, in MuJoCo (``system.type: laikago``,
``system.settings.engine: mujoco``).

The same experiment as the pybullet engine's (:mod:`robustness_ros.core.systems.bullet.laikago`):
the same URDF (compiled by MuJoCo, :mod:`.model`), settings, disturbance kinds, failure
predicates, upright-and-at-rest recovery and settling onto the standing fixed point, read by the
engine-neutral legged layer (:mod:`robustness_ros.core.systems.legged`). What differs is how
trials run: a batch of them is rolled out in chunks of steps by ``mujoco.rollout`` and decided by
the compiled rule with no Python per step (:mod:`.batch`, :mod:`.kernel`), so this system is a
BatchSystem (``run_batch``) and a batch gives exactly its trials' one-by-one results.

A disturbance's forcing is applied as MuJoCo applied forces: a push on the trunk's centre of
mass, the ground shake as the inertial force ``-m_b a(t)`` on every body (a uniform field, as
the pybullet engine's change of gravity), a joint torque on the joints' degrees of freedom.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import mujoco
import numpy as np

from ...dynamics.attractors import Attractor
from ...dynamics.loop import settle_fixed_point
from ...dynamics.recovery import RECOVERED, RecoveryRule, reason
from ...model.experiment import Experiment, ExperimentError
from ...model.system import Trajectory, TrialResult
from ..disturbances import Disturbance
from ..legged.layout import LeggedLayout
from ..legged.observe import euler_from_quaternion, fall_limits, quaternion_from_euler, upright_scale
from ..legged.spec import BASE_COORDINATES, LeggedSpec
from ..settled import SettledSystem
from ..urdf import resolve_urdf
from .batch import MujocoBatch, Rule, run_trials
from .kernel import observe_states
from .model import LeggedModel


class MujocoLaikago(LeggedSpec, SettledSystem):
    """Laikago standing under PD control in MuJoCo; see the module docstring."""

    @classmethod
    def check(cls, experiment: Experiment) -> tuple[dict, dict]:
        settings, failure = super().check(experiment)
        if settings["control_mode"] != "torque":
            raise ExperimentError(f"system.settings.control_mode: engine mujoco runs the SI torque PD ('torque'); "
                                  f"{settings['control_mode']!r} is pybullet's motor model")
        return settings, failure

    def __init__(self, experiment: Experiment):
        super().__init__(experiment)
        st = self.settings
        self.robot = LeggedModel.load(resolve_urdf(st["urdf"]))
        self.layout = LeggedLayout.from_names(self.robot.joint_names, self.robot.link_names, st)
        self.robot.compile(self.dt, self.gravity, st["mujoco_integrator"], st["mujoco_cone"], self.layout.foot_links,
                           st["mujoco_noslip_iterations"])
        self.check_coordinates()
        self._coords = np.array([self.coordinate_names().index(c) for c in self.coordinates], dtype=np.int64)
        self.engine = MujocoBatch(self.robot, st["mujoco_threads"])
        self._scratch = mujoco.MjData(self.robot.model)
        self._start: np.ndarray | None = None
        self._upright = st["recovery"] == "upright"
        try:
            self.set_parameters(experiment.parameters.defaults())
        except Exception:
            self.close()
            raise

    # ---- design and settling --------------------------------------------------------

    @property
    def is_settled(self) -> bool:
        return self._start is not None

    def coordinate_names(self) -> list[str]:
        return list(BASE_COORDINATES) + self.robot.joint_names

    def joint_names(self) -> list[str]:
        return self.robot.joint_names

    def apply_parameters(self, values: dict[str, float]) -> None:
        self._start = None
        self._values = dict(values)
        self._target = self.layout.target(values)
        self.robot.apply_design(values, self._target)

    def observe(self, states: np.ndarray) -> np.ndarray:
        """The observation ``(n, 12 + joints)`` of full states ``(n, size)``: base position,
        roll, pitch, yaw, world twist, joint positions (the order of :meth:`coordinate_names`)."""
        lay = self.robot.layout
        return observe_states(np.atleast_2d(states), lay.qpos, lay.qvel, lay.joint_qpos, lay.joint_qvel)

    def settle(self) -> Attractor:
        """Stand the robot in its pose 1 mm above the floor and step it until its generalized
        velocities show a fixed point (then polished); that state starts every trial."""
        m, d = self.robot.model, self.robot.data
        mujoco.mj_resetData(m, d)
        base = self.robot.base_qposadr
        d.qpos[base:base + 7] = [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]
        d.qpos[self.robot.joint_qposadr] = self._target
        mujoco.mj_kinematics(m, d)
        d.qpos[base + 2] += 1e-3 - self.robot.lowest_point(d)

        def advance(step: int) -> None:
            mujoco.mj_step(m, d)

        found = settle_fixed_point(lambda: d.qvel.copy(), advance, self.dt, self.eps, self.window_steps,
                                   self.settle_steps)
        start = self.robot.get_state(d)
        obs = self.observe(start)[0]
        if found is None:
            raise self.settle_failed(obs[self._coords])
        self._start = start
        attractor = self.settled(found, obs[self._coords])
        self._rule = self._make_rule(obs)
        return attractor

    def _make_rule(self, settled: np.ndarray) -> Rule:
        if self._upright:
            target, rule = Attractor("fixed_point", ["upright_rest"], np.zeros((1, 1))), \
                RecoveryRule(1.0, self.window_steps, self.max_steps)
        else:
            target, rule = self.recovery()
        ref, angular, phase_free = target.target()
        return Rule(t0=float(self._start[self.robot.layout.time]), dt=self.dt, max_steps=self.max_steps,
                    upright=self._upright, coords=self._coords,
                    ref3=settled[2:5].copy(), scale=upright_scale(self.settings), limits=fall_limits(self.failure),
                    state_limit=self.failure["state_limit"], use_contacts=bool(self.failure["non_foot_contact"]),
                    target=ref, angular=angular, phase_free=phase_free, params=rule.params())

    # ---- trials ---------------------------------------------------------------------

    def run_trial(self, disturbance, record: bool = False) -> TrialResult:
        return self.run_batch(np.asarray(disturbance, dtype=float)[None, :], record)[0]

    def run_batch(self, disturbances: np.ndarray, record: bool = False) -> list[TrialResult]:
        """Every disturbance's trial, decided as one batch (the one-by-one results)."""
        wall0 = time.perf_counter()
        plans = [Disturbance.from_vector(self.space, self.space.vector(v), self.settings, self.dt)
                 for v in np.atleast_2d(disturbances)]
        starts = np.array([self.disturbed_start(p) for p in plans])
        outcomes = run_trials(self.engine, self._rule, starts, self._forcing(plans),
                              np.array([p.forcing_steps for p in plans]),
                              self.decimation if record else 0, self.max_record)
        wall = (time.perf_counter() - wall0) / len(plans)
        results = []
        for plan, out in zip(plans, outcomes, strict=True):
            distance = out.distance if np.isfinite(out.distance) else out.last_finite
            results.append(TrialResult(
                recovered=out.code == RECOVERED, reason=reason(out.code, self.reasons),
                sim_duration=out.steps * self.dt, wall_duration=wall,
                trajectory=self.trajectory(out.rows, out.row_steps, plan) if record else None,
                info={"distance": distance, "converged_step": out.steps if out.code == RECOVERED else -1}))
        return results

    def disturbed_start(self, plan: Disturbance) -> np.ndarray:
        """The settled state with the disturbance's initial part: a drop lifts (and tilts) the
        trunk, legs as settled, so its lowest point is ``drop_height`` above the settled one's."""
        state = self._start.copy()
        if not (plan.drop_height or plan.drop_velocity or plan.drop_pitch):
            return state
        lay = self.robot.layout
        lift = plan.drop_height
        if plan.drop_pitch:
            low = self.robot.lowest_point(self.robot.set_state(state, self._scratch))
            w, x, y, z = state[lay.qpos + 3:lay.qpos + 7]
            roll, pitch, yaw = euler_from_quaternion(x, y, z, w)
            x, y, z, w = quaternion_from_euler(roll, pitch + plan.drop_pitch, yaw)
            state[lay.qpos + 3:lay.qpos + 7] = [w, x, y, z]
            lift += low - self.robot.lowest_point(self.robot.set_state(state, self._scratch))
        state[lay.qpos + 2] += lift
        state[lay.qvel + 2] -= plan.drop_velocity
        return state

    def _forcing(self, plans: Sequence[Disturbance]):
        """The applied forces of trials ``active`` over steps ``[first, first + nstep)``: the push
        on the trunk, the shake's ``-m_b a(t)`` on every body, the joint torque (None: nothing acts)."""
        lay, robot = self.robot.layout, self.robot
        base = robot.body_ids[0]
        masses = robot.body_masses()
        dofs = lay.qfrc + robot.joint_dofs
        torque_mask = self.layout.torque_mask

        def forces(active: np.ndarray, first: int, nstep: int) -> np.ndarray | None:
            out = None
            steps = first + np.arange(nstep)
            for a, i in enumerate(active):
                plan = plans[i]
                if first >= plan.forcing_steps:
                    continue
                if out is None:
                    out = np.zeros((len(active), nstep, lay.forcing_size))
                on = steps < plan.push_steps
                out[a, on, lay.xfrc + 6 * base:lay.xfrc + 6 * base + 3] = plan.push
                on = steps < plan.shake_steps
                if on.any():
                    w = 2.0 * np.pi * plan.shake_frequency
                    accel = -plan.shake_amplitude * w * w * np.sin(w * steps[on] * self.dt)
                    columns = lay.xfrc + 6 * np.arange(1, len(masses)) + plan.shake_axis
                    out[np.ix_([a], np.flatnonzero(on), columns)] = -accel[None, :, None] * masses[None, None, 1:]
                on = steps < plan.torque_steps
                out[np.ix_([a], np.flatnonzero(on), dofs)] = plan.joint_torque * torque_mask
            return out

        return forces

    # ---- recording ------------------------------------------------------------------

    def trajectory(self, rows: np.ndarray, steps: np.ndarray, plan: Disturbance) -> Trajectory:
        """The recorded states as a trajectory: joints, base pose, motor torques (the servos'
        clipped PD torque, plus a joint_torque disturbance while it acts) and link frames."""
        lay, robot = self.robot.layout, self.robot
        q, qd = rows[:, lay.joint_qpos], rows[:, lay.joint_qvel]
        effort = robot.servo_torques(q, qd)
        effort[steps < plan.torque_steps] += plan.joint_torque * self.layout.torque_mask
        quat = rows[:, lay.qpos + 3:lay.qpos + 7]
        pose = np.concatenate([rows[:, lay.qpos:lay.qpos + 3], quat[:, 1:], quat[:, :1]], axis=1)
        return self.make_trajectory(steps * self.dt, q, qd, pose, effort, robot.link_poses_of(rows, self._scratch),
                                    [robot.base_link, *robot.link_names], robot.link_parents())

    def close(self) -> None:
        engine = getattr(self, "engine", None)
        if engine is not None:
            engine.close()
