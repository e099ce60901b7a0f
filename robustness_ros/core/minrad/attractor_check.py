"""Before any radius is measured: is the settled state the attractor it should be, and an attractor at all?

A zero-disturbance trial passes on an unstable equilibrium too (a pendulum balanced upright
stays up when nobody pushes), and so does a short trial from a tiny push when the state
drifts away slowly: "back within eps for one window" is not stability. So the check also
runs *probes* from a tiny sphere around the settled state (``attractor.stability_radius``,
normalised, ``attractor.stability_samples`` directions) with no recovery rule, for
``attractor.stability_horizon`` seconds (default twice ``system.t_max``), and asks how
their distance to the attractor evolves (:mod:`~..dynamics.probes`): the peak distance over
``(0, H/2]`` (the early peak) and over ``(3H/4, H]`` (the late one). The settled state is an
attractor when every probe ran to ``H`` without a failure, ended within ``attractor.eps``,
and did not grow past its response to the kick: its late peak is at most
:data:`GROWTH_TOLERANCE` times the early one (a plateau on a neighbouring state within eps,
such as a legged robot resting a fraction of a millimetre from where it settled, is not
growth), or below :data:`FLOOR` ``* eps`` (round-off). When a probe grew within eps, the
undisturbed system is probed too (:attr:`AttractorCheck.drift`): a settled state that creeps
(a robot's feet sliding at a constant rate) raises every probe's distance as much as its own,
so growth is judged on each probe's excess over it, provided the drift does not accelerate
(:func:`creeps`). Otherwise the run is refused with the growth found, unless ``attractor.stability_check`` is false. A
system without ``probe`` (an external simulator) gets the earlier check: each probe is an
ordinary trial that must recover; :attr:`AttractorCheck.method` says which check ran (and
the run's log says so when it was the earlier one).

What the system found wrong while settling (an attractor that is not the expected one)
comes back with every trial result and is collected here, so it reaches the run's result,
its log and the user. The check's trials are the run's first
(:data:`~..model.records.ORIGIN_ITERATION`); the run hands them to its context once the log
that should hold them is open.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..evaluation.trials import system_warnings
from ..model.records import ORIGIN_ITERATION, TrialRecord
from ..model.spaces import DisturbanceSpace
from ..model.system import TrialResult
from .sampling import random_directions

GROWTH_TOLERANCE = 1.1  # late peak / early peak above this is growth
FLOOR = 1e-3            # fraction of eps below which a distance is round-off, whatever its growth
RECOVERY_NOTE = ("attractor check: the system has no probe(), so its probes only had to recover within "
                 "attractor.eps for attractor.window, which a slowly unstable state can pass")


class AttractorError(ValueError):
    """The settled state is not an attractor; the message says what failed and how to override."""


def probe_times(horizon: float) -> tuple[float, ...]:
    """The ends of the intervals a probe reports peaks over: quarters of the horizon."""
    return tuple(horizon * k / 4 for k in (1, 2, 3, 4))


def probe_verdict(result: TrialResult, eps: float, drift: TrialResult | None = None) -> tuple[str, float]:
    """Why one probe shows the settled state is not an attractor ('' when it does not) and
    its growth factor (late peak / early peak; inf for a failure). ``drift``: the undisturbed
    system probed over the same horizon; its peaks are the settled state's own creep, and only
    the probe's excess over them counts as growth (the probe must still end within ``eps``)."""
    if not result.recovered:
        return f"{result.reason or 'failed'} at t = {result.sim_duration:.3g} s", math.inf
    peaks, times = result.info["peaks"], result.info["probe_times"]
    if not peaks[3] <= eps:
        early = max(peaks[0], peaks[1])
        return (f"distance {early:.3g} at {interval(times, peaks[0] >= peaks[1])} and {peaks[3]:.3g} at "
                f"t in ({times[2]:g}, {times[3]:g}] s, beyond attractor.eps = {eps:g}"), math.inf
    if drift is not None:   # peak minus peak is at most the peak distance between the two runs
        peaks = [max(p - o, 0.0) for p, o in zip(peaks, drift.info["peaks"], strict=True)]
    # the early peak is the larger of the first two quarters: a stable system's largest excursion
    # is its response to the kick, a weakly unstable one grows past it
    first = peaks[0] >= peaks[1]
    early, late = max(peaks[0], peaks[1]), peaks[3]
    growth = late / early if early > 0 else (math.inf if late > 0 else 1.0)
    if late >= FLOOR * eps and late > GROWTH_TOLERANCE * max(early, FLOOR * eps):
        rate = math.log(growth) / (times[3] - times[1]) if math.isfinite(growth) else math.inf
        what = "distance beyond the undisturbed run's own" if drift is not None else "distance"
        return (f"{what} grew from {early:.3g} at {interval(times, first)} to {late:.3g} at t in ({times[2]:g}, "
                f"{times[3]:g}] s: growth factor {growth:.3g} over {times[3] - times[1]:g} s ({rate:.3g} / s)"), growth
    return "", growth


def interval(times, first: bool) -> str:
    """The early peak's interval: the first quarter or the second."""
    return f"t in (0, {times[0]:g}] s" if first else f"t in ({times[0]:g}, {times[1]:g}] s"


def only_grew(result: TrialResult, eps: float) -> bool:
    """The probe ran to the horizon and ended within ``eps`` but was judged to grow: growth the
    undisturbed system's own drift may explain."""
    return bool(result.recovered and result.info.get("verdict") and result.info["peaks"][3] <= eps)


def creeps(drift: TrialResult, eps: float) -> bool:
    """The undisturbed system, probed, ran to the horizon within ``eps`` and does not
    accelerate away (its last quarter's rise at most :data:`GROWTH_TOLERANCE` times the one
    before, or all of it round-off): a creep (a settled robot sliding or sinking at a constant
    rate) that every trajectory shares, not a slow instability of its own."""
    if not (drift.recovered and "peaks" in drift.info):
        return False
    peaks = drift.info["peaks"]
    rise, before = peaks[3] - peaks[2], peaks[2] - peaks[1]
    return peaks[3] <= eps and (peaks[3] < FLOOR * eps or rise <= GROWTH_TOLERANCE * max(before, 0.0))


@dataclass
class AttractorCheck:
    """The zero disturbance and the tiny sphere around it, simulated. ``method``:
    ``"contraction"`` (probes), ``"recovery"`` (the system cannot probe: ordinary trials) or
    ``"origin"`` (the check is off)."""

    origin: TrialResult
    probes: list[TrialResult]
    radius: float
    records: list[TrialRecord] = field(default_factory=list)
    simulations: int = 0
    executed: int = 0
    cancelled: bool = False
    eps: float = math.inf
    method: str = "origin"
    drift: TrialResult | None = None

    @property
    def warnings(self) -> list[str]:
        return system_warnings([self.origin, *self.probes])

    @property
    def notes(self) -> list[str]:
        """What the run's log should say about the check itself (the earlier check ran)."""
        return [RECOVERY_NOTE] if self.method == "recovery" else []

    @property
    def stable(self) -> bool:
        """The origin recovered and no probe showed the settled state is not an attractor."""
        return self.origin.recovered and not self.verdicts()

    def verdicts(self) -> list[tuple[str, float]]:
        """(why, growth) of every probe that showed the settled state is not an attractor."""
        out = []
        for p in self.probes:
            if "verdict" in p.info:
                why, growth = p.info["verdict"], p.info["growth"]
            else:
                why, growth = ("" if p.recovered else (p.reason or "failed")), (1.0 if p.recovered else math.inf)
            if why:
                out.append((why, growth))
        return out

    def problem(self) -> str:
        """Why the settled state is not an attractor ('' when it is)."""
        if not self.origin.recovered:
            return ""  # the origin's own failure is reported as R* = 0 by the run
        bad = self.verdicts()
        if not bad:
            return ""
        if self.method == "recovery":
            reasons = sorted({why for why, _ in bad})
            found = f"did not return ({', '.join(reasons)})"
        else:
            worst = max(bad, key=lambda v: v[1])[0]
            found = f"did not stay (worst: {worst})"
        return (f"the settled state is not an attractor (unstable equilibrium or saddle): {len(bad)} of "
                f"{len(self.probes)} disturbances of |u| = {self.radius:g} {found}; set "
                "attractor.stability_check: false to measure it anyway")


def check_attractor(evaluate: Callable, space: DisturbanceSpace, *, radius: float, samples: int, seed: int,
                    should_stop: Callable[[], bool] | None = None, probe: Callable | None = None,
                    eps: float = math.inf) -> AttractorCheck:
    """Simulate the zero disturbance, then ``samples`` disturbances of norm ``radius`` (iid
    uniform directions from ``seed``; 0 samples: the origin only). ``evaluate`` is the pool's
    ``evaluate(physical, on_result=, should_stop=, stop_on_failure=)`` for ordinary trials,
    ``probe`` the same for probe trials (None: the probes are ordinary trials)."""
    d = space.dim
    rng = np.random.default_rng([int(seed), 0x5EED])  # its own stream: the run's draws are unchanged
    points = np.vstack([np.zeros((1, d)), radius * random_directions(int(samples), d, rng)])
    physical = space.to_physical(points)
    records: list[TrialRecord] = []
    calls = [(evaluate, 0, 1), ((probe or evaluate), 1, len(points))] if samples else [(evaluate, 0, 1)]
    results: list[TrialResult] = []
    executed, cancelled = 0, False
    for call, lo, hi in calls:
        ev = call(physical[lo:hi], should_stop=should_stop, stop_on_failure=False)
        results += list(ev.results)
        executed += ev.executed
        if ev.cancelled or len(ev.results) < hi - lo:
            cancelled = True
            break
    probes = results[1:]
    method = "origin" if not samples else ("contraction" if probes and all("peaks" in p.info for p in probes)
                                           else "recovery")
    for result in probes:
        if "peaks" in result.info:
            result.info["verdict"], result.info["growth"] = probe_verdict(result, eps)
    drift = None
    if method == "contraction" and not cancelled and any(only_grew(p, eps) for p in probes):
        # a probe grew but stayed within eps: is it the kick's growth or the settled state's own creep?
        ev = probe(physical[:1], should_stop=should_stop, stop_on_failure=False)
        executed += ev.executed
        cancelled = bool(ev.cancelled or not ev.results)
        if ev.results:
            drift = ev.results[0]
            results.append(drift)
            points, physical = np.vstack([points, points[:1]]), np.vstack([physical, physical[:1]])
            if creeps(drift, eps):
                for result in probes:
                    if only_grew(result, eps):
                        result.info["verdict"], result.info["growth"] = probe_verdict(result, eps, drift)
    for result in probes:  # a probe that ran to the horizon but grew did not recover
        if result.info.get("verdict") and result.recovered:
            result.recovered, result.reason = False, "not_contracting"
    for i, result in enumerate(results):
        records.append(TrialRecord(i, ORIGIN_ITERATION, float(np.linalg.norm(points[i])), points[i].copy(),
                                   physical[i].copy(), result, "origin" if i == 0 else "attractor"))
    return AttractorCheck(results[0] if results else TrialResult.failure("cancelled"), probes, radius, records,
                          len(results), executed, cancelled=cancelled or not results, eps=eps, method=method,
                          drift=drift)


def check_experiment(experiment, evaluate: Callable, seed: int,
                     should_stop: Callable[[], bool] | None = None, probe: Callable | None = None) -> AttractorCheck:
    """The experiment's attractor check: the origin, and the tiny sphere unless
    ``attractor.stability_check`` is false (then the origin only); ``probe`` evaluates
    probe trials (:func:`probe_times` of ``attractor.stability_horizon``)."""
    att = experiment.attractor
    return check_attractor(evaluate, experiment.space, radius=att.stability_radius,
                           samples=att.stability_samples if att.stability_check else 0, seed=seed,
                           should_stop=should_stop, probe=probe, eps=att.eps)


def refuse_unstable(experiment, check: AttractorCheck) -> None:
    """Raise :class:`AttractorError` when the check found the settled state is not an attractor."""
    problem = check.problem()
    if problem and experiment.attractor.stability_check:
        raise AttractorError(f"{experiment.name}: {problem}")
