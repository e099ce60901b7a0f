"""The one engine of a minRad run: batches sent to the pool, counted, recorded, budgeted.

Every strategy (:mod:`.bisection`, :mod:`.critical`) asks the :class:`Session` to simulate
batches of normalised points. The session folds one-sided dimensions (``u_i`` and ``-u_i``
are the same physical trial there; a strategy that keeps its points as drawn turns it off),
checks ``should_stop`` and the budgets before sending, maps the points to physical units,
reports every decided trial (:class:`TrialRecord`) and every iteration
(:class:`IterationRecord`: one per batch, or one per strategy step with ``record=False``
batches and :meth:`Session.record`) to the run's context (:mod:`.context`), keeps the closest
failure seen (the certified upper end) and the uniform spheres (the profile and the lower end).
It also reports the trials that ran but count for nothing (``counted`` False): those past a
batch's deciding failure, and, at :meth:`Session.finish`, points run ahead that the run never
asked for. Trial ids number every reported trial, so a log holds each simulation once.

A batch's points are chosen before it is sent, from the run's generator and earlier results
only, and the pool decides a stop-at-first-failure batch by its lowest-index failure, so the
run is identical for any number of workers. A batch may carry points run ahead of need on idle
workers (:mod:`.lookahead`); they change nothing but ``executed``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..model.records import ORIGIN_ITERATION, IterationRecord, TrialRecord
from ..model.spaces import DisturbanceSpace
from ..model.system import TrialResult
from .confidence import SphereSample, lower_end
from .context import RunContext
from .lookahead import Lookahead
from .rays import Ray, ahead_points
from .sampling import random_directions


class Cancelled(Exception):
    """``should_stop`` fired, or the pool returned an undecided batch."""


class OutOfBudget(Exception):
    """A budget cannot pay for the next batch."""


class Budget:
    """Simulations a step may still spend (``math.inf``: no limit)."""

    def __init__(self, left: float):
        self.left = left if left == math.inf else int(left)


class Session:
    """Sends batches for one run (see the module docstring). ``total`` caps the run's
    counted simulations (None: no cap); ``fold`` maps points onto the folded orthant of
    one-sided dimensions before they are simulated and recorded."""

    def __init__(self, evaluate: Callable, space: DisturbanceSpace, context: RunContext, *, max_radius: float,
                 confidence: float, total: int | None = None, idle_workers: Callable[[], int] | None = None,
                 fold: bool = True):
        self.evaluate, self.space, self.d, self.context = evaluate, space, space.dim, context
        self.ahead = Lookahead(idle_workers)
        self.mask = np.array([dim.one_sided for dim in space.dimensions], dtype=bool)
        if not (fold and self.mask.any()):
            self.mask = None
        self.total = Budget(math.inf if total is None else total)
        self.max_radius, self.confidence = max_radius, confidence
        self._ahead_meta: dict[bytes, tuple[int, str]] = {}  # point run ahead -> (iteration, phase) of its batch
        self.simulations = 0          # decided (counted) trials
        self.executed = 0             # every trial started, discarded ones too
        self.phase_simulations: dict[str, int] = {}
        self.history: list[IterationRecord] = []
        self.spheres: list[SphereSample] = []
        self.best: np.ndarray | None = None  # the closest failing point, normalised (folded)
        self.best_r = math.inf
        self._trial_id = 0
        self.results: list[TrialResult] = []  # every decided result (for the warnings systems attach)
        self.last_flags: list[bool] = []  # the decided part of the last batch, also when it was cancelled
        self.check = None  # the attractor check the run started with (its origin is the run's)

    # ---- the start ---------------------------------------------------------------------

    def start_after(self, check) -> None:
        """Count the trials of an attractor check (:mod:`.attractor_check`) as the run's own."""
        self.check = check
        self.simulations, self.executed, self._trial_id = check.simulations, check.executed, len(check.records)
        self.phase_simulations["attractor"] = check.simulations
        self.results.extend([check.origin, *check.probes])

    def origin(self, record: bool = True) -> TrialResult:
        """The zero disturbance's trial: the attractor check's when the run has one, else
        simulated now (``record``: as an iteration of its own)."""
        if self.check is not None:
            if self.check.cancelled:
                raise Cancelled
            return self.check.origin
        self.run(np.zeros((1, self.d)), True, "origin", record=record)
        return self.results[-1]

    # ---- geometry of the folded space ------------------------------------------------

    def fold(self, points: np.ndarray) -> np.ndarray:
        """The canonical representative of points or directions: ``|u_i|`` on one-sided dimensions."""
        if self.mask is None:
            return points
        points = np.array(points, dtype=float)
        points[..., self.mask] = np.abs(points[..., self.mask])
        return points

    def project(self, direction: np.ndarray) -> np.ndarray:
        """The closest point of a plane ``n'.x = 1`` within the folded orthant lies along ``n'``
        with its negative one-sided components zeroed (KKT); identity without one-sided dimensions."""
        if self.mask is None:
            return direction
        out = np.array(direction, dtype=float)
        out[self.mask] = np.maximum(out[self.mask], 0.0)
        n = np.linalg.norm(out)
        return out / n if n > 0 else direction

    # ---- batches ---------------------------------------------------------------------

    def run(self, points: np.ndarray, stop_on_failure: bool, phase: str, budget: Budget | None = None,
            ahead: np.ndarray | None = None, *, record: bool = True, radius: float | None = None) -> list[bool]:
        """Simulate normalised ``points``; returns the recovered flags of the decided prefix
        (all of them without ``stop_on_failure``). ``ahead``: points the run may ask for next,
        simulated alongside (without ``stop_on_failure`` or for one point) and kept. ``record``:
        the batch is an iteration record of its own; ``radius``: the radius its trial records
        say (default each point's norm). Raises :class:`OutOfBudget` before sending a batch a
        budget cannot pay for, :class:`Cancelled` when stopped."""
        points = self.fold(np.asarray(points, dtype=float).reshape(-1, self.d))
        self.last_flags: list[bool] = []
        if (budget is not None and len(points) > budget.left) or len(points) > self.total.left:
            raise OutOfBudget
        if self.context.should_stop():
            raise Cancelled
        iteration = len(self.history)
        trial_iteration = ORIGIN_ITERATION if phase == "origin" else iteration
        physical = self.space.to_physical(points)
        first_id = self._trial_id

        def on_result(i: int, result: TrialResult) -> None:
            r = float(np.linalg.norm(points[i])) if radius is None else radius
            self.context.trial(TrialRecord(first_id + i, trial_iteration, r, points[i].copy(), physical[i].copy(),
                                           result, phase))

        extra: list[tuple[int, TrialResult]] = []
        results, executed, cancelled = self._simulate(points, stop_on_failure, on_result, ahead, trial_iteration,
                                                      phase, lambda i, r: extra.append((i, r)))
        flags = [bool(r.recovered) for r in results]
        self.results.extend(results)
        n = len(flags)
        self._trial_id += n
        for i, r in extra:  # after the counted ones, in index order
            self._report_extra(trial_iteration, points[i], physical[i], r, phase, radius)
        self.simulations += n
        self.executed += executed
        self.phase_simulations[phase] = self.phase_simulations.get(phase, 0) + n
        self.last_flags = flags
        self.total.left -= n
        if budget is not None:
            budget.left -= n
        for p, ok in zip(points, flags, strict=False):
            r = float(np.linalg.norm(p))
            if not ok and r < self.best_r:
                self.best, self.best_r = p.copy(), r
        if record:
            self._record(iteration, points, flags, phase)
        decided = n == len(points) or (stop_on_failure and n > 0 and not flags[-1])
        if cancelled or not decided:
            raise Cancelled
        return flags

    def _report_extra(self, iteration: int, point: np.ndarray, physical: np.ndarray, result: TrialResult,
                      phase: str, radius: float | None = None) -> None:
        """Report a trial that ran but counts for nothing (it takes a trial id all the same)."""
        if not self.context.wants_extra:
            return
        r = float(np.linalg.norm(point)) if radius is None else radius
        self.context.extra(TrialRecord(self._trial_id, iteration, r, point.copy(),
                                       np.asarray(physical, dtype=float).copy(), result, phase, counted=False))
        self._trial_id += 1

    def finish(self) -> None:
        """Report the points run ahead that the run never asked for (at its end, also a cancelled one)."""
        for point, result in self.ahead.drain():
            iteration, phase = self._ahead_meta.get(point.tobytes(), (len(self.history), "ahead"))
            self._report_extra(iteration, point, self.space.to_physical(point[None])[0], result, phase)

    def _simulate(self, points: np.ndarray, stop_on_failure: bool, on_result, ahead, iteration: int = 0,
                  phase: str = "", on_extra=None) -> tuple[list, int, bool]:
        """(decided results of ``points``, trials started, cancelled): kept ones if all of
        them were run ahead, else a pool batch carrying the ``ahead`` points too. Trials
        past the deciding failure go to ``on_extra(index, result)`` when the context keeps them."""
        kept = self.ahead.take(points)
        if kept is not None:
            for i, r in enumerate(kept):
                on_result(i, r)
            return kept, 0, False
        n = len(points)
        if ahead is None or (stop_on_failure and n > 1):  # one point's stop rule changes nothing
            ahead = np.zeros((0, self.d))
        batch = np.concatenate([points, self.fold(np.asarray(ahead, dtype=float).reshape(-1, self.d))])
        stop_on_failure = stop_on_failure and len(batch) == n

        def report(i: int, result: TrialResult) -> None:
            if i < n:
                on_result(i, result)

        extra = {"on_extra": on_extra} if self.context.wants_extra and on_extra is not None and stop_on_failure \
            else {}
        ev = self.evaluate(self.space.to_physical(batch), on_result=report, should_stop=self.context.should_stop,
                           stop_on_failure=stop_on_failure, **extra)
        self.ahead.measure(ev.results)
        self.ahead.keep(batch[n:], ev.results[n:])
        for p in batch[n:len(ev.results)]:
            self._ahead_meta[p.tobytes()] = (iteration, phase)
        return ev.results[:n], ev.executed, ev.cancelled

    def run_rays(self, rays: list[Ray], phase: str, budget: Budget | None) -> None:
        """Advance every unfinished ray by one point per batch (all simulated, no stopping)
        until all are done; idle workers run the points each ray tests next ahead of need."""
        while True:
            active = [r for r in rays if not r.done]
            if not active:
                return
            radii = [r.next_radius() for r in active]
            room = self.ahead.room(len(active))
            ahead = ahead_points(active, radii, room) if room else []
            flags = self.run(np.array([t * r.direction for r, t in zip(active, radii, strict=True)]), False,
                             phase, budget, ahead=np.array(ahead) if ahead else None)
            for r, t, ok in zip(active, radii, flags, strict=True):
                r.tested(t, ok)

    def uniform(self, radius: float, n: int, rng: np.random.Generator, phase: str, budget: Budget | None = None,
                extend: bool = False) -> np.ndarray | None:
        """Up to ``n`` iid uniform points on ``|u| = radius`` (fewer when a budget binds), stopping
        at the first failure; the sphere is recorded for the profile (``extend``: more samples
        of the last sphere, which all recovered). Returns the failing point, or None."""
        n = min(n, self.total.left, budget.left if budget is not None else n)
        if n <= 0:
            raise OutOfBudget
        pts = radius * random_directions(n, self.d, rng)
        last = self.spheres[-1] if self.spheres else None
        if not (extend and last is not None and last.radius == radius and last.failures == 0):
            last = SphereSample(float(radius), phase, 0, 0, False)
            self.spheres.append(last)
        try:
            flags = self.run(pts, True, phase, budget)
        finally:  # a cancelled batch still counts what it decided
            last.samples += len(self.last_flags)
            last.failures += self.last_flags.count(False)
            last.sequential = last.failures > 0
        return self.fold(pts[len(flags) - 1]) if not flags[-1] else None

    def lower_end(self) -> tuple[float, int, float | None]:
        """``(radius, samples, bound)`` of the largest all-recovered sphere below the closest failure."""
        return lower_end(self.spheres, None if self.best is None else self.best_r, self.confidence)

    def record(self, record: IterationRecord) -> None:
        """An iteration a strategy put together from ``record=False`` batches (the bisection's)."""
        self.history.append(record)
        self.context.iteration(record)

    def _record(self, iteration: int, points: np.ndarray, flags: list[bool], phase: str) -> None:
        radii = np.linalg.norm(points, axis=1)
        radius = float(radii[0]) if np.allclose(radii, radii[0]) else float(radii.mean())
        failures = flags.count(False)
        self.record(IterationRecord(iteration, radius, failures == 0, len(flags), len(points), failures,
                                    self.lower_end()[0], self.best_r if self.best is not None else self.max_radius,
                                    self.simulations, phase=phase))
