"""Refining a failing disturbance into the closest point of the failure boundary.

The boundary radius along a direction is a function on the sphere; its minimum is R*. From a
bracketed boundary point, :func:`refine_planes` takes *tangent-plane steps*: boundary points
on ``d - 1`` rays at ``EPS`` rad around the current direction and the current point define a
secant hyperplane ``n'.x = 1``; its closest point to the origin is the next direction (exact
on a flat boundary, fast on smooth ones). One simulation at ``r_hi - eta`` in that direction
accepts the step (it fails) or halves it along the great circle. When the planes keep
overpromising (a kink, a rough boundary) :func:`refine_es` continues: a (1+1)-ES on directions
that only accepts proposals that fail below the current radius. :func:`refine` is the two in
sequence. Each returns the final point and a status: ``converged``, ``stalled`` or
``abandoned`` (the plane predicts nothing below ``target``, the best radius found elsewhere).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from .rays import Ray, unit
from .sampling import slerp, tangent_basis
from .session import Budget, Session

EPS = 0.2            # rad, angle of the secant rays around the current direction
MAX_PLANES = 12      # plane fits per refinement
HALVINGS = 2         # a rejected step is halved this often before the planes are given up
ES_SIGMA = 0.1       # rad, the ES's first step when the planes stalled
ES_SIGMA_MIN = 0.005
ES_BATCH = 4         # proposals per batch (the step sizes the sequential ES would use)


@dataclass
class BoundaryPoint:
    """A direction with its boundary bracketed in ``[lo, hi]`` (``hi`` fails)."""

    direction: np.ndarray
    lo: float
    hi: float


def _plane(points: np.ndarray) -> np.ndarray | None:
    """``n'`` with ``n'.x = 1`` through the rows of ``points`` (least squares when fewer than d)."""
    sol, *_ = np.linalg.lstsq(points, np.ones(len(points)), rcond=None)
    return sol if np.all(np.isfinite(sol)) and np.linalg.norm(sol) > 0 else None


def _secant_rays(session: Session, rng, v: np.ndarray, m0: float, anchor: np.ndarray, width: float, eta: float,
                 r_max: float, budget: Budget) -> list[Ray]:
    """Boundary points on ``d - 1`` rays around ``v``; a ray without a failure up to ``r_max``
    is replaced by its mirror image."""
    d = session.d
    basis = tangent_basis(v, rng)
    rays: list[Ray] = []
    for sign in (1.0, -1.0):
        todo = range(d - 1) if sign > 0 else [i for i, r in enumerate(rays) if r.hi is None]
        batch = []
        for i in todo:
            u = session.fold(math.cos(EPS) * v + sign * math.sin(EPS) * basis[i])
            guess = 1.0 / float(anchor @ u) if anchor @ u > 0 else None
            batch.append(Ray(u, eta, r_max, guess=guess, width=width))
        if not batch:
            break
        session.run_rays(batch, "normal", budget)
        if sign > 0:
            rays = batch
        else:
            for i, r in zip(todo, batch, strict=True):
                rays[i] = r
    return rays


def refine_planes(session: Session, rng, start: BoundaryPoint, budget: Budget, eta: float, r_max: float,
                  target: float | None = None) -> tuple[BoundaryPoint, str]:
    """Tangent-plane steps from ``start`` (see the module docstring)."""
    if session.d == 1:
        return start, "converged"
    cur = start
    normal, surprise = None, None       # the last plane's unit normal; |actual - predicted| of the last step
    prev_plane, surprised, n_surprised = None, False, 0
    for _ in range(MAX_PLANES):
        v, m0 = cur.direction, (cur.lo + cur.hi) / 2
        anchor = normal / float(normal @ (m0 * v)) if normal is not None and normal @ v > 0 else v / m0
        width = max(2 * eta, surprise if surprise is not None else 0.5 * m0 * math.sin(EPS))
        rays = _secant_rays(session, rng, v, m0, anchor, width, eta, r_max, budget)
        plane = _plane(np.array([m0 * v] + [r.mid * r.direction for r in rays if r.hi is not None]))
        if plane is None:
            return cur, "stalled"
        normal = unit(plane)
        active = [plane]
        x = plane / float(plane @ plane)
        if surprised and prev_plane is not None and prev_plane @ x < 1:
            # the last step overshot a crease: the minimum of the two planes' maximum is on their ridge
            planes = np.array([prev_plane, plane])
            lam = np.linalg.solve(planes @ planes.T, np.ones(2))
            if np.all(lam > 0):
                x, active = planes.T @ lam, [prev_plane, plane]
        prev_plane = plane
        cand = session.project(unit(x))
        predicted = max((1.0 / float(p @ cand) if p @ cand > 0 else math.inf) for p in active)
        gain = m0 - predicted
        if gain < eta / 2:
            return cur, "converged"
        if target is not None and predicted > target - eta:
            return cur, "abandoned"
        angle = math.acos(float(np.clip(cand @ v, -1.0, 1.0)))
        for k in range(HALVINGS + 1):
            threshold = cur.hi - eta  # a rejected step costs one simulation
            pred = max((1.0 / float(p @ cand) if p @ cand > 0 else math.inf) for p in active)
            pred = pred if math.isfinite(pred) else None
            ray = Ray(cand, eta, r_max, hi=threshold, guess=pred, width=max(2 * eta, 0.25 * gain))
            ahead = _step_ahead(session, ray, threshold, slerp(v, cand, 0.5), k == 0 and angle < EPS)
            if session.run(threshold * cand[None, :], True, "step", budget, ahead=ahead)[0]:
                if k == 0 and angle < EPS:  # a step below the secants' spacing: the model's resolution
                    return cur, "converged"
                cand = slerp(v, cand, 0.5)
                continue
            session.run_rays([ray], "step", budget)
            surprise = abs(ray.mid - pred) if pred is not None else None
            surprised = pred is not None and (m0 - ray.mid) < 0.5 * (m0 - pred)
            n_surprised = n_surprised + 1 if surprised else 0
            cur = BoundaryPoint(cand, ray.lo, ray.hi)
            if n_surprised > 1:  # the planes keep overpromising: not smooth here
                return cur, "stalled"
            if surprise is not None and surprise < eta:
                return cur, "converged"  # the boundary is where the plane said: its minimum
            break
        else:
            return cur, "stalled"
    return cur, "stalled"


def _step_ahead(session: Session, ray: Ray, threshold: float, halved: np.ndarray, last: bool) -> np.ndarray | None:
    """What a step check tests next, for idle workers (:mod:`.lookahead`): the first point of
    the bracketing ray if the check fails, then the halved step's check if it recovers."""
    room = session.ahead.room(1)
    if not room:
        return None
    points = [copy.deepcopy(ray).next_radius() * ray.direction]
    if not last:
        points.append(threshold * halved)
    return np.array(points[:room])


def refine_es(session: Session, rng, start: BoundaryPoint, budget: Budget, eta: float,
              sigma: float = ES_SIGMA) -> tuple[BoundaryPoint, str]:
    """(1+1)-ES with threshold acceptance: propose ``normalise(v + sigma z)`` (a tangent
    Gaussian step) at radius ``(1 - delta) r_hi``; a failure is accepted. ``delta =
    sigma^2 / 2`` (a flat boundary's gain for that step), at least ``eta / (2 r_hi)``; the
    one-fifth rule adapts ``sigma``. ``ES_BATCH`` proposals go out at once with
    stop-at-first-failure, with the step sizes the sequential ES would use after each
    rejection, so its counted simulations are the sequential ES's."""
    d = session.d
    v, hi = start.direction, start.hi
    if d == 1:
        return start, "converged"
    up, down = math.exp(0.8), math.exp(-0.2)
    while sigma > ES_SIGMA_MIN:
        pts, sigmas, dirs = [], [], []
        s = sigma
        for _ in range(ES_BATCH):
            z = rng.standard_normal(d)
            z -= (z @ v) * v
            u = unit(v + z * (s / math.sqrt(d - 1)))
            pts.append((1 - max(s * s / 2, eta / (2 * hi))) * hi * u)
            sigmas.append(s)
            dirs.append(u)
            s *= down
        flags = session.run(np.array(pts), True, "es", budget)
        if not flags[-1]:
            j = len(flags) - 1
            v, hi = unit(session.fold(dirs[j])), float(np.linalg.norm(pts[j]))
            sigma = sigmas[j] * up
        else:
            sigma = s
    return BoundaryPoint(v, 0.0, hi), "converged"


def refine(session: Session, rng, start: BoundaryPoint, budget: Budget, eta: float, r_max: float,
           target: float | None = None) -> tuple[BoundaryPoint, str]:
    """Tangent-plane steps; if they stall, the ES continues from the best point with the budget left."""
    cur, status = refine_planes(session, rng, start, budget, eta, r_max, target)
    if status != "stalled":
        return cur, status
    return refine_es(session, rng, cur, budget, eta)
