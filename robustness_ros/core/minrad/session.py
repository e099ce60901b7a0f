"""The batches of one critical-radius run: sent to the pool, counted, recorded, budgeted.

Every step of :mod:`.critical` asks the :class:`Session` to simulate a batch of normalised
points. The session folds one-sided dimensions (``u_i`` and ``-u_i`` are the same physical
trial there), checks ``should_stop`` and the budgets before sending, maps the points to
physical units, reports every decided trial (:class:`TrialRecord`) and every batch
(:class:`IterationRecord`, its ``phase`` says which step sent it), keeps the closest failure
seen (the certified upper end) and the uniform spheres (the profile and the lower end).
With ``on_extra`` it also reports the trials that ran but count for nothing (``counted``
False): those past a batch's deciding failure, and, at :meth:`Session.finish`, points run
ahead that the run never asked for. Trial ids number every reported trial, so a log holds
each simulation once.

A batch's points are chosen before it is sent, from the run's generator and earlier results
only, and the pool decides a stop-at-first-failure batch by its lowest-index failure, so the
run is identical for any number of workers. A batch may carry points run ahead of need on idle
workers (:mod:`.lookahead`); they change nothing but ``executed``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..model.records import IterationRecord, TrialRecord
from ..model.spaces import DisturbanceSpace
from ..model.system import TrialResult
from .lookahead import Lookahead
from .profile import SphereSample, lower_end
from .sampling import random_directions


class Cancelled(Exception):
    """``should_stop`` fired, or the pool returned an undecided batch."""


class OutOfBudget(Exception):
    """A budget cannot pay for the next batch."""


class Budget:
    """Simulations a step may still spend."""

    def __init__(self, left: int):
        self.left = int(left)


class Session:
    """Sends batches for one run (see the module docstring)."""

    def __init__(self, evaluate: Callable, space: DisturbanceSpace, *, total: int, max_radius: float,
                 confidence: float, should_stop: Callable[[], bool] | None = None,
                 on_trial: Callable[[TrialRecord], None] | None = None,
                 on_iteration: Callable[[IterationRecord], None] | None = None,
                 idle_workers: Callable[[], int] | None = None,
                 on_extra: Callable[[TrialRecord], None] | None = None):
        self.evaluate, self.space, self.d = evaluate, space, space.dim
        self.ahead = Lookahead(idle_workers)
        self.mask = np.array([dim.one_sided for dim in space.dimensions], dtype=bool)
        if not self.mask.any():
            self.mask = None
        self.total = Budget(total)
        self.max_radius, self.confidence = max_radius, confidence
        self.should_stop, self.on_trial, self.on_iteration = should_stop, on_trial, on_iteration
        self.on_extra = on_extra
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

    # ---- geometry of the folded space ------------------------------------------------

    def start_after(self, simulations: int, executed: int, trials: int, results) -> None:
        """Count trials simulated before this session (an attractor check) as the run's."""
        self.simulations, self.executed, self._trial_id = simulations, executed, trials
        self.phase_simulations["attractor"] = simulations
        self.results.extend(results)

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
            ahead: np.ndarray | None = None) -> list[bool]:
        """Simulate normalised ``points``; returns the recovered flags of the decided prefix
        (all of them without ``stop_on_failure``). ``ahead``: points the run may ask for next,
        simulated alongside (without ``stop_on_failure`` or for one point) and kept. Raises
        :class:`OutOfBudget` before sending a batch a budget cannot pay for, :class:`Cancelled`
        when stopped."""
        points = self.fold(np.asarray(points, dtype=float).reshape(-1, self.d))
        self.last_flags: list[bool] = []
        if (budget is not None and len(points) > budget.left) or len(points) > self.total.left:
            raise OutOfBudget
        if self.should_stop is not None and self.should_stop():
            raise Cancelled
        iteration = len(self.history)
        trial_iteration = -1 if phase == "origin" else iteration  # TrialRecord: -1 is the zero-disturbance check
        physical = self.space.to_physical(points)
        first_id = self._trial_id

        def on_result(i: int, result: TrialResult) -> None:
            if self.on_trial is not None:
                self.on_trial(TrialRecord(first_id + i, trial_iteration, float(np.linalg.norm(points[i])),
                                          points[i].copy(), physical[i].copy(), result, phase))

        extra: list[tuple[int, TrialResult]] = []
        results, executed, cancelled = self._simulate(points, stop_on_failure, on_result, ahead, trial_iteration,
                                                      phase, lambda i, r: extra.append((i, r)))
        flags = [bool(r.recovered) for r in results]
        self.results.extend(results)
        n = len(flags)
        self._trial_id += n
        for i, r in extra:  # after the counted ones, in index order
            self._report_extra(trial_iteration, points[i], physical[i], r, phase)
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
        self._record(iteration, points, flags, phase)
        decided = n == len(points) or (stop_on_failure and n > 0 and not flags[-1])
        if cancelled or not decided:
            raise Cancelled
        return flags

    def _report_extra(self, iteration: int, point: np.ndarray, physical: np.ndarray, result: TrialResult,
                      phase: str) -> None:
        """Report a trial that ran but counts for nothing (it takes a trial id all the same)."""
        if self.on_extra is None:
            return
        self.on_extra(TrialRecord(self._trial_id, iteration, float(np.linalg.norm(point)), point.copy(),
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
        past the deciding failure go to ``on_extra(index, result)`` when a caller wants them."""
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

        extra = {"on_extra": on_extra} if self.on_extra is not None and on_extra is not None else {}
        ev = self.evaluate(self.space.to_physical(batch), on_result=report, should_stop=self.should_stop,
                           stop_on_failure=stop_on_failure, **extra)
        self.ahead.observe(ev.results)
        self.ahead.keep(batch[n:], ev.results[n:])
        for p in batch[n:len(ev.results)]:
            self._ahead_meta[p.tobytes()] = (iteration, phase)
        return ev.results[:n], ev.executed, ev.cancelled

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

    def _record(self, iteration: int, points: np.ndarray, flags: list[bool], phase: str) -> None:
        radii = np.linalg.norm(points, axis=1)
        radius = float(radii[0]) if np.allclose(radii, radii[0]) else float(radii.mean())
        failures = flags.count(False)
        rec = IterationRecord(iteration, radius, failures == 0, len(flags), len(points), failures,
                              self.lower_end()[0], self.best_r if self.best is not None else self.max_radius,
                              self.simulations, phase=phase)
        self.history.append(rec)
        if self.on_iteration is not None:
            self.on_iteration(rec)
