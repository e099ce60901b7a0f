"""One pybullet DIRECT world per process: built once, reset between trials by restoreState.

Contact pairs are processed in a deterministic order, so the same disturbance from the
same saved state gives a bit-identical trial whatever ran before. A restore brings back
positions, velocities and contacts but not what was set through
``changeDynamics``, ``setGravity`` or motor commands, so the world keeps a list of
*re-apply hooks* that :meth:`BulletWorld.restore` calls after every restore.
"""

from __future__ import annotations

from collections.abc import Callable

import pybullet
from pybullet_utils.bullet_client import BulletClient

from ..urdf import resolve_urdf
from .quiet import quiet_c_output


class BulletWorld:
    """A headless pybullet world with a fixed time step ``dt`` and gravity ``gravity`` (m/s^2,
    pointing down -z)."""

    def __init__(self, dt: float, gravity: float = 9.81, solver_iterations: int | None = None):
        with quiet_c_output():  # connect prints 'argv[0]=' from C
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.dt = float(dt)
        self.gravity = float(gravity)
        self.solver_iterations = solver_iterations
        self._reapply: list[Callable[[], None]] = []
        self._configure()

    def _configure(self) -> None:
        c = self.client
        c.setTimeStep(self.dt)
        c.setGravity(0.0, 0.0, -self.gravity)
        # without it, the order of contact pairs depends on the world's history, and two
        # trials from the same restoreState drift apart (measured: different trial lengths)
        c.setPhysicsEngineParameter(deterministicOverlappingPairs=1)
        if self.solver_iterations:
            c.setPhysicsEngineParameter(numSolverIterations=int(self.solver_iterations))

    def set_solver(self, iterations: int | None = None, substeps: int | None = None) -> None:
        """pybullet's constraint-solver iterations per step (its default: 50) and sub-steps per
        step (default 1): both are physics engine parameters, which a restore keeps. Fewer is
        cheaper; a system's settings choose them by measurement (docs/bullet.md)."""
        if iterations:
            self.solver_iterations = int(iterations)
            self.client.setPhysicsEngineParameter(numSolverIterations=int(iterations))
        if substeps:
            self.client.setPhysicsEngineParameter(numSubSteps=int(substeps))

    def load(self, urdf: str, position=(0.0, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0),
             fixed_base: bool = False, flags: int = 0) -> int:
        return self.client.loadURDF(resolve_urdf(urdf), list(position), list(orientation),
                                    useFixedBase=fixed_base, flags=flags)

    def on_restore(self, hook: Callable[[], None]) -> None:
        """Call ``hook`` after every :meth:`restore` (dynamics changes, motor commands)."""
        self._reapply.append(hook)

    def save(self) -> int:
        return self.client.saveState()

    def restore(self, state_id: int) -> None:
        """restoreState, then the world settings and every re-apply hook."""
        self.client.restoreState(stateId=state_id)
        self.client.setGravity(0.0, 0.0, -self.gravity)
        for hook in self._reapply:
            hook()

    def discard(self, state_id: int) -> None:
        self.client.removeState(state_id)

    def step(self) -> None:
        self.client.stepSimulation()

    def close(self) -> None:
        try:
            self.client.disconnect()
        except pybullet.error:
            pass
