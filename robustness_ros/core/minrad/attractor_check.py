"""Before any radius is measured: is the settled state the attractor it should be, and an attractor at all?

A zero-disturbance trial passes on an unstable equilibrium too (a pendulum balanced upright
stays up when nobody pushes), so the check also runs trials from a tiny sphere around the
settled state (``attractor.stability_radius``, normalised, ``attractor.stability_samples``
directions): every one must recover. One that does not means "the settled state is not an
attractor (unstable equilibrium or saddle)", and the run is refused unless
``attractor.stability_check`` is false. What the system found wrong while settling (an
attractor that is not the expected one) comes back with every trial result and is
collected here, so it reaches the run's result, its log and the user. The check's trials
are the run's first (:data:`~..model.records.ORIGIN_ITERATION`); the run hands them to its
context once the log that should hold them is open.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..evaluation.trials import system_warnings
from ..model.records import ORIGIN_ITERATION, TrialRecord
from ..model.spaces import DisturbanceSpace
from ..model.system import TrialResult
from .sampling import random_directions


class AttractorError(ValueError):
    """The settled state is not an attractor; the message says what failed and how to override."""


@dataclass
class AttractorCheck:
    """The zero disturbance and the tiny sphere around it, simulated."""

    origin: TrialResult
    probes: list[TrialResult]
    radius: float
    records: list[TrialRecord] = field(default_factory=list)
    simulations: int = 0
    executed: int = 0
    cancelled: bool = False

    @property
    def warnings(self) -> list[str]:
        return system_warnings([self.origin, *self.probes])

    @property
    def stable(self) -> bool:
        """The origin and every probe recovered."""
        return self.origin.recovered and all(p.recovered for p in self.probes)

    def problem(self) -> str:
        """Why the settled state is not an attractor ('' when it is)."""
        if not self.origin.recovered:
            return ""  # the origin's own failure is reported as R* = 0 by the run
        bad = [p for p in self.probes if not p.recovered]
        if not bad:
            return ""
        reasons = sorted({p.reason or "failed" for p in bad})
        return (f"the settled state is not an attractor (unstable equilibrium or saddle): {len(bad)} of "
                f"{len(self.probes)} disturbances of |u| = {self.radius:g} did not return ({', '.join(reasons)}); "
                "set attractor.stability_check: false to measure it anyway")


def check_attractor(evaluate: Callable, space: DisturbanceSpace, *, radius: float, samples: int, seed: int,
                    should_stop: Callable[[], bool] | None = None) -> AttractorCheck:
    """Simulate the zero disturbance, then ``samples`` disturbances of norm ``radius`` (iid
    uniform directions from ``seed``; 0 samples: the origin only). ``evaluate`` is the pool's
    ``evaluate(physical, on_result=, should_stop=, stop_on_failure=)``."""
    d = space.dim
    rng = np.random.default_rng([int(seed), 0x5EED])  # its own stream: the run's draws are unchanged
    points = np.vstack([np.zeros((1, d)), radius * random_directions(int(samples), d, rng)])
    physical = space.to_physical(points)
    records: list[TrialRecord] = []

    def on_result(i: int, result: TrialResult) -> None:
        rec = TrialRecord(i, ORIGIN_ITERATION, float(np.linalg.norm(points[i])), points[i].copy(),
                          physical[i].copy(), result, "origin" if i == 0 else "attractor")
        records.append(rec)

    ev = evaluate(physical, on_result=on_result, should_stop=should_stop, stop_on_failure=False)
    results = list(ev.results)
    if ev.cancelled or not results:
        return AttractorCheck(results[0] if results else TrialResult.failure("cancelled"), results[1:], radius,
                              records, len(results), ev.executed, cancelled=True)
    return AttractorCheck(results[0], results[1:], radius, records, len(results), ev.executed)


def check_experiment(experiment, evaluate: Callable, seed: int,
                     should_stop: Callable[[], bool] | None = None) -> AttractorCheck:
    """The experiment's attractor check: the origin, and the tiny sphere unless
    ``attractor.stability_check`` is false (then the origin only)."""
    att = experiment.attractor
    return check_attractor(evaluate, experiment.space, radius=att.stability_radius,
                           samples=att.stability_samples if att.stability_check else 0, seed=seed,
                           should_stop=should_stop)


def refuse_unstable(experiment, check: AttractorCheck) -> None:
    """Raise :class:`AttractorError` when the check found the settled state is not an attractor."""
    problem = check.problem()
    if problem and experiment.attractor.stability_check:
        raise AttractorError(f"{experiment.name}: {problem}")
