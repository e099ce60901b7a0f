"""minRad: bisection over radii for the minimal radius R* of the recoverable set.

The loop is the seed's (DESIGN.md 1): bracket ``[0, R_max]``, start at ``R = R_max``, test
``n_s`` points on the sphere ``|u| = R`` (normalised D); the first failure ends the
iteration with ``R_hi = R``, all recovering gives ``R_lo = R``; next ``R`` is the midpoint;
after ``n_i`` iterations the resolution is ``R_max * 2^-n_i``. The zero disturbance is
simulated first (an origin that fails means R* = 0).

Strategies differ only in *which* points an iteration tests, so the bracket logic, the
counting and the determinism are shared:

- ``"bisection"``: the seed's ``n_s`` iid uniform points.
- ``"adaptive"``: remembers where it failed. After a failure away from the known centre it
  locates the centre of the failing cap on that sphere (chord midpoints along great circles,
  see :meth:`_Adaptive.refine`; these *probe* simulations are counted). Later iterations
  test the centre first (caps shrink towards it as the radius drops), then a few points
  scattered around it, then ``n_s`` fresh iid uniform points. Near an anisotropic minimum
  the failing set is a small cap that uniform points almost never hit; centring on the
  failures walks into it (bench/bench_minrad.py: > 50x fewer simulations in d = 4 and 6).

Determinism with parallel evaluation: an iteration's points are drawn before any is
simulated, in a fixed order, from a generator seeded by ``seed``; the outcome is decided by
the lowest-index failing point and later points are discarded. Radius, history, counted
simulations and closest failure are therefore identical for any number of workers;
``simulations_total`` also counts the discarded (wasted) simulations.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from ..evaluation.contract import Evaluation, as_should_stop
from ..model.records import IterationRecord, TrialRecord
from ..model.spaces import DisturbanceSpace
from ..model.system import TrialResult
from .confidence import clopper_pearson_upper
from .sampling import directions_near, random_directions, random_rotation

STRATEGIES = ("bisection", "adaptive")
ORIGIN_ITERATION = -1  # the iteration number of the zero-disturbance check


class MinRadError(ValueError):
    """Invalid minRad settings; the message names the setting."""


@dataclass
class MinRadResult:
    """The estimate: ``R*`` lies in ``[radius, radius_upper]`` (normalised units).

    ``radius`` (= R_lo) is the largest radius whose samples all recovered;
    ``radius_upper`` the smallest radius with a failing sample (``max_radius`` when none
    failed). ``failure_fraction_bound`` bounds the failing fraction of the sphere at
    ``radius`` with ``confidence`` (Clopper-Pearson from its uniform samples; ``None`` when
    no radius was accepted).
    """

    radius: float
    radius_upper: float
    resolution: float
    history: list[IterationRecord]
    simulations: int
    simulations_total: int
    closest_failure: np.ndarray | None
    closest_failure_normalized: np.ndarray | None
    closest_failure_norm: float | None
    failure_fraction_bound: float | None
    confidence: float
    warnings: list[str]
    cancelled: bool
    strategy: str
    seed: int
    samples: int
    iterations: int
    max_radius: float
    dimension_names: list[str] = field(default_factory=list)
    origin_recovered: bool = True
    log_path: str | None = None  # the run's MCAP log, when one was written (MinRadRun)

    def to_dict(self) -> dict:
        """JSON-ready (lists instead of arrays)."""
        out = asdict(self)
        for key in ("closest_failure", "closest_failure_normalized"):
            value = getattr(self, key)
            out[key] = None if value is None else [float(v) for v in value]
        return out


class _Bisection:
    """The seed's sampling: ``n_s`` iid uniform points per radius."""

    name = "bisection"

    def __init__(self, d: int, samples: int):
        self.d, self.samples = d, samples

    def propose(self, radius: float, rng: np.random.Generator) -> tuple[np.ndarray, int]:
        """Unit directions for this iteration and how many of them (the last ones) are
        iid uniform (what the confidence bound may count)."""
        return random_directions(self.samples, self.d, rng), self.samples

    def observe(self, directions: np.ndarray, failed_index: int | None) -> None:
        """Learn from an iteration's outcome (the index of its deciding failure, or None)."""

    def needs_refine(self, failed_index: int) -> bool:
        """Whether to call :meth:`refine` after this failure."""
        return False

    def refine(self, direction: np.ndarray, simulate, rng: np.random.Generator) -> None:
        """Extra simulations on the current sphere after a failure (none for the seed's)."""


class _Cancelled(Exception):
    """should_stop fired during a strategy's extra simulations."""


class _Adaptive(_Bisection):
    """Failure-following sampling (see the module docstring)."""

    name = "adaptive"
    CHORD_STEPS = 5  # bisection steps per chord end: the cap's width to 2^-5 of the search range
    SWEEPS = 5       # at most this many centring sweeps per new cap (stops once the centre settles)

    def __init__(self, d: int, samples: int):
        super().__init__(d, samples)
        self.center: np.ndarray | None = None  # centre of the closest failing cap found
        self.angle = math.pi / 2                # that cap's angular radius, rad
        self.scatter = max(2, samples // 4)     # points around the centre per iteration

    def propose(self, radius, rng):
        exploit = np.zeros((0, self.d))
        if self.center is not None:
            # caps shrink towards their centre as the radius drops: look there first
            exploit = np.vstack([self.center, directions_near(self.center, 0.5 * self.angle, self.scatter, rng)])
        return np.vstack([exploit, random_directions(self.samples, self.d, rng)]), self.samples

    def observe(self, directions, failed_index):
        if failed_index is None:
            self.angle = max(1e-3, self.angle * 0.7)

    def needs_refine(self, failed_index: int) -> bool:
        """A failure away from the known centre: locate the centre of its cap."""
        return failed_index != 0 or self.center is None

    def refine(self, direction: np.ndarray, simulate, rng: np.random.Generator) -> None:
        """Centre the failing cap around ``direction`` on the current sphere: along ``d - 1``
        orthogonal great circles through the running centre, bisect for where the cap ends
        on both sides and move to the chord's midpoint (exact for a small round cap in one
        sweep); sweep again while the centre still moves. ``simulate(directions) -> failed
        flags`` runs points of the current sphere."""
        c = _unit(np.asarray(direction, dtype=float))
        span = min(math.pi / 2, 2.5 * self.angle) if self.center is not None else math.pi / 2
        for _ in range(self.SWEEPS):
            c, moved, halves = self._sweep(c, span, simulate, rng)
            if halves:
                self.angle = float(max(1e-3, np.sqrt(np.mean(np.square(halves)))))
                span = min(math.pi / 2, 2.5 * self.angle)
            if moved < 2 * span * 2.0 ** -self.CHORD_STEPS:
                break
        self.center = c

    def _sweep(self, c, span, simulate, rng):
        basis = random_rotation(self.d, rng)
        halves, moved, done = [], 0.0, []
        for b in basis:
            t = b - (b @ c) * c
            for prev in done:  # orthogonal to the directions swept so far
                t = t - (t @ prev) * prev
            if np.linalg.norm(t) < 1e-6:
                continue
            t = _unit(t)
            lo, hi = np.zeros(2), np.full(2, span)  # inside at lo, outside (or range end) at hi
            for _ in range(self.CHORD_STEPS):
                mid = (lo + hi) / 2
                failed = simulate(np.array([math.cos(mid[0]) * c + math.sin(mid[0]) * t,
                                            math.cos(mid[1]) * c - math.sin(mid[1]) * t]))
                lo = np.where(failed, mid, lo)
                hi = np.where(failed, hi, mid)
            ends = (lo + hi) / 2
            shift = (ends[0] - ends[1]) / 2
            c = _unit(math.cos(shift) * c + math.sin(shift) * t)
            moved += shift ** 2
            halves.append((ends[0] + ends[1]) / 2)
            done.append(t)
            if len(done) == self.d - 1:
                break
        return c, math.sqrt(moved), halves


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise MinRadError(f"{name}: must be a positive integer, got {value!r}")
    return int(value)


def check_settings(samples, iterations, max_radius, strategy, seed) -> None:
    """Raise :class:`MinRadError` naming the first invalid setting."""
    _positive_int(samples, "samples")
    _positive_int(iterations, "iterations")
    if iterations > 52:
        raise MinRadError(f"iterations: {iterations} is more than 52 (below float resolution)")
    if isinstance(max_radius, bool) or not isinstance(max_radius, (int, float)) or not (
            math.isfinite(max_radius) and max_radius > 0):
        raise MinRadError(f"max_radius: must be a positive finite number, got {max_radius!r}")
    if strategy not in STRATEGIES:
        raise MinRadError(f"strategy: unknown strategy {strategy!r}; known: {list(STRATEGIES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise MinRadError(f"seed: must be an integer >= 0, got {seed!r}")


Evaluate = Callable[..., Evaluation]


def minimal_radius(
    evaluate: Evaluate,
    space: DisturbanceSpace,
    *,
    samples: int = 16,
    iterations: int = 8,
    max_radius: float = 1.0,
    strategy: str = "bisection",
    seed: int = 0,
    confidence: float = 0.95,
    on_trial: Callable[[TrialRecord], None] | None = None,
    on_iteration: Callable[[IterationRecord], None] | None = None,
    should_stop: Callable[[], bool] | threading.Event | None = None,
) -> MinRadResult:
    """Run minRad. ``evaluate(physical (n, d), on_result=, should_stop=) -> Evaluation``
    simulates a batch with minRad's stop-on-first-failure rule (e.g. a partial
    :meth:`EvaluationPool.evaluate`; it is also called with ``stop_on_failure=False`` for
    the adaptive strategy's probes). ``should_stop`` is a callable or a ``threading.Event``."""
    check_settings(samples, iterations, max_radius, strategy, seed)
    should_stop = as_should_stop(should_stop)
    max_radius = float(max_radius)
    d = space.dim
    rng = np.random.default_rng(int(seed))
    sampler = (_Adaptive if strategy == "adaptive" else _Bisection)(d, int(samples))
    history: list[IterationRecord] = []
    warnings: list[str] = []
    counts = {"counted": 0, "total": 0, "trial_id": 0}
    cancelled = False

    def run(normalized: np.ndarray, iteration: int, radius: float, stop_on_failure: bool = True) -> Evaluation:
        physical = space.to_physical(normalized)

        def on_result(i: int, result: TrialResult) -> None:
            if on_trial is not None:
                on_trial(TrialRecord(counts["trial_id"] + i, iteration, radius, normalized[i].copy(),
                                     physical[i].copy(), result))

        ev = evaluate(physical, on_result=on_result, should_stop=should_stop, stop_on_failure=stop_on_failure)
        counts["trial_id"] += len(ev.results)
        counts["counted"] += len(ev.results)
        counts["total"] += ev.executed
        return ev

    def result(r_lo, r_hi, closest, bound_n, origin_ok=True) -> MinRadResult:
        bound = clopper_pearson_upper(0, bound_n, confidence) if bound_n else None
        return MinRadResult(
            radius=float(r_lo), radius_upper=float(r_hi), resolution=max_radius * 2.0 ** -iterations,
            history=history, simulations=counts["counted"], simulations_total=counts["total"],
            closest_failure=None if closest is None else space.to_physical(closest),
            closest_failure_normalized=closest,
            closest_failure_norm=None if closest is None else float(np.linalg.norm(closest)),
            failure_fraction_bound=bound, confidence=confidence, warnings=warnings, cancelled=cancelled,
            strategy=strategy, seed=int(seed), samples=int(samples), iterations=int(iterations),
            max_radius=max_radius, dimension_names=space.names, origin_recovered=origin_ok)

    origin = run(np.zeros((1, d)), ORIGIN_ITERATION, 0.0)
    if origin.cancelled or not origin.results:
        cancelled = True
        return result(0.0, max_radius, None, 0)
    if not origin.results[0].recovered:
        reason = origin.results[0].reason or "failed"
        warnings.append(f"the undisturbed system does not recover ({reason}): R* = 0; check the attractor "
                        "and failure criteria")
        return result(0.0, 0.0, np.zeros(d), 0, origin_ok=False)

    r_lo, r_hi, radius = 0.0, max_radius, max_radius
    closest: np.ndarray | None = None
    bound_n = 0
    for it in range(iterations):
        if should_stop is not None and should_stop():
            cancelled = True
            break
        directions, n_uniform = sampler.propose(radius, rng)
        points = radius * directions
        ev = run(points, it, radius)
        if ev.cancelled:
            cancelled = True
            break
        failed = ev.first_failure
        if failed is None:
            r_lo, bound_n = radius, n_uniform
        else:
            r_hi = radius
            closest = points[failed].copy()
        sampler.observe(directions, failed)
        n_probes = 0
        if failed is not None and sampler.needs_refine(failed):
            def simulate(dirs, it=it, radius=radius):
                nonlocal n_probes
                pev = run(radius * dirs, it, radius, stop_on_failure=False)
                n_probes += len(pev.results)
                if pev.cancelled or len(pev.results) < len(dirs):
                    raise _Cancelled
                return np.array([not r.recovered for r in pev.results])
            try:
                sampler.refine(directions[failed], simulate, rng)
            except _Cancelled:
                cancelled = True
        rec = IterationRecord(it, radius, failed is None, len(ev.results), len(points), int(failed is not None),
                              r_lo, r_hi, counts["counted"], n_probes)
        history.append(rec)
        if on_iteration is not None:
            on_iteration(rec)
        if cancelled:
            break
        if r_lo >= max_radius:
            break
        radius = (r_lo + r_hi) / 2

    went_up = [h.all_recovered for h in history]
    if history and r_lo >= max_radius:
        warnings.append(f"every sample recovered at max_radius = {max_radius:g}: R* >= max_radius; "
                        "increase max_radius to measure it")
    elif len(went_up) >= 2 and not any(went_up) and not cancelled:
        warnings.append(f"the history only went down: R* < {r_hi:g}, below the smallest radius tested; "
                        "max_radius is too large or iterations too few")
    elif len(went_up) >= 3 and not went_up[0] and all(went_up[1:]) and not cancelled:
        warnings.append(f"the history only went up after max_radius: R* is within {r_hi - r_lo:g} of "
                        f"max_radius = {max_radius:g}; max_radius may be too small")
    return result(r_lo, r_hi, closest, bound_n)
