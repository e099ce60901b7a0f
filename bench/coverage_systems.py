"""Synthetic recover/fail systems with a known R*, for the coverage bench.

Each system is a vectorised ``batch(S) -> bool array`` (True = recovered) on *physical*
points ``S`` of shape ``(n, d)``, as :func:`robustness_ros.estimate_min_radius` calls it. A
:class:`Case` pairs a system with its :class:`DisturbanceSpace` and its exact R*. Spaces have
bounds ``[-1, 1]`` (physical = normalised) or ``[0, 1]`` on one-sided dimensions: there the
space itself folds ``u_i -> |u_i|``, as it does for a real drop height, so a folded system
is a plain system on the positive side and its R* is the minimum over that orthant.

Families (``make_case(name, seed)`` draws one random instance):

- half-spaces ``u.n < c`` (random unit normal, ``c`` in [0.4, 0.6]): R* = c;
- thin ellipsoids (semi-axes in [1.5, 3] but one in [0.4, 0.6], axis-aligned or rotated):
  two thin failing caps near R* = the short axis;
- balls: every point beyond R* fails;
- one-sided: a half-space whose normal points to the negative side of a one-sided dimension
  (the folded minimum sits on the fold plane: a kink), one with a positive component there
  (two mirror-image minima in the unfolded space), a rotated thin ellipsoid with two
  one-sided dimensions;
- kink undeclared: the fold-kink system folding ``u0`` itself on a two-sided space, a crease
  of the boundary the algorithm is not told about;
- two basins: two half-spaces in roughly opposite directions, R* 0.05 apart;
- star2d: a 2-D recoverable set with a wavy, non-convex boundary (R* by brute force);
- island2d: star2d plus a small failing disc inside the recoverable set;
- interior sets that reach no outer sphere: half of a thin shell (d = 2, 4, 6), rays that fail,
  recover and fail again (a shell band inside a half-space), a narrow cone, a small island;
- two regions: half-spaces at 0.45 and 0.50 in independent directions (d = 7).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from robustness_ros import Dimension, DisturbanceSpace


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def random_rotation(d: int, rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((d, d)))
    return q * np.sign(np.diag(r))


def space_of(d: int, one_sided=()) -> DisturbanceSpace:
    """Bounds ``[-1, 1]`` (physical = normalised), ``[0, 1]`` on the ``one_sided`` dimensions."""
    return DisturbanceSpace([Dimension(f"u{i}", 0.0 if i in one_sided else -1.0, 1.0) for i in range(d)])


# ---------------------------------------------------------------- systems (physical points)
class HalfSpace:
    """Fails iff ``s . normal >= c``."""

    def __init__(self, normal, c: float):
        self.normal, self.c = unit(normal), float(c)

    def __call__(self, S):
        return np.asarray(S, dtype=float) @ self.normal < self.c


class Ellipsoid:
    """Recovers iff inside the ellipsoid with semi-axes ``axes`` along the columns of ``rotation``."""

    def __init__(self, axes, rotation=None):
        self.axes = np.asarray(axes, dtype=float)
        self.rotation = np.eye(len(self.axes)) if rotation is None else np.asarray(rotation, dtype=float)

    def __call__(self, S):
        Y = np.asarray(S, dtype=float) @ self.rotation
        return np.sum((Y / self.axes) ** 2, axis=1) < 1.0


class Union:
    """Fails iff any member fails (several failing basins)."""

    def __init__(self, systems):
        self.systems = list(systems)

    def __call__(self, S):
        out = np.ones(len(S), dtype=bool)
        for system in self.systems:
            out &= system(S)
        return out


class Folded:
    """``system`` seeing ``|s_i|`` on ``dims``: a fold the space is *not* told about (two-sided
    dimensions), so the failing set has a crease the refinement does not know is there."""

    def __init__(self, system, dims):
        self.system, self.dims = system, list(dims)

    def __call__(self, S):
        S = np.array(S, dtype=float)
        S[:, self.dims] = np.abs(S[:, self.dims])
        return self.system(S)


class Star2D:
    """Recovers iff ``|s| < rho(theta)``, ``rho = r0 + sum a_k cos(k theta + phi_k)``: a wavy
    boundary with several local minima of the boundary radius."""

    def __init__(self, r0: float, terms):
        self.r0, self.terms = float(r0), [(int(k), float(a), float(p)) for k, a, p in terms]

    def rho(self, theta):
        theta = np.asarray(theta, dtype=float)
        out = np.full(theta.shape, self.r0)
        for k, a, p in self.terms:
            out = out + a * np.cos(k * theta + p)
        return out

    def min_rho(self) -> float:
        """``min rho`` by brute force: 2^20 angles, then golden-section search in the cells
        of the best few (no formula, so a wrong R* cannot agree with a wrong estimator)."""
        n = 1 << 20
        th = np.arange(n) * (2 * math.pi / n)
        r = self.rho(th)
        best = float(r.min())
        for i in np.argsort(r)[:8]:
            a, b = th[i] - 2 * math.pi / n, th[i] + 2 * math.pi / n
            for _ in range(40):
                m1, m2 = b - 0.618034 * (b - a), a + 0.618034 * (b - a)
                a, b = (a, m2) if self.rho(m1) < self.rho(m2) else (m1, b)
            best = min(best, float(self.rho((a + b) / 2)))
        return best

    def __call__(self, S):
        S = np.asarray(S, dtype=float)
        return np.linalg.norm(S, axis=1) < self.rho(np.arctan2(S[:, 1], S[:, 0]))


class Island2D:
    """A :class:`Star2D` plus a failing disc (``centre``, ``radius``) inside it."""

    def __init__(self, star: Star2D, centre, radius: float):
        self.star, self.centre, self.radius = star, np.asarray(centre, dtype=float), float(radius)

    def __call__(self, S):
        S = np.asarray(S, dtype=float)
        return self.star(S) & (np.linalg.norm(S - self.centre, axis=1) >= self.radius)


class Shell:
    """Fails iff ``r0 < |s| < r0 + width`` and ``s . normal > cos_min |s|``: a part of a shell
    inside the recoverable set, reaching no sphere beyond ``r0 + width`` (R* = r0)."""

    def __init__(self, normal, r0: float, width: float, cos_min: float = 0.0):
        self.normal, self.r0, self.width, self.cos_min = unit(normal), float(r0), float(width), float(cos_min)

    def __call__(self, S):
        S = np.asarray(S, dtype=float)
        r = np.linalg.norm(S, axis=1)
        inside = (r > self.r0) & (r < self.r0 + self.width) & (S @ self.normal > self.cos_min * r)
        return ~inside


class Cone:
    """Fails iff the angle between ``s`` and ``axis`` is below ``half_angle`` and ``|s| > r0``
    (a narrow failing spike, R* = r0)."""

    def __init__(self, axis, half_angle: float, r0: float):
        self.axis, self.cos, self.r0 = unit(axis), math.cos(half_angle), float(r0)

    def __call__(self, S):
        S = np.asarray(S, dtype=float)
        r = np.linalg.norm(S, axis=1)
        return ~((r > self.r0) & (S @ self.axis > self.cos * r))


class Island:
    """Fails iff ``|s - centre| < radius``: a small failing ball inside the recoverable set."""

    def __init__(self, centre, radius: float):
        self.centre, self.radius = np.asarray(centre, dtype=float), float(radius)

    def __call__(self, S):
        return np.linalg.norm(np.asarray(S, dtype=float) - self.centre, axis=1) >= self.radius


# ---------------------------------------------------------------- R* of folded sets
def folded_halfspace_r_star(normal, c: float, dims) -> float:
    """``min |w|`` with ``w . n >= c`` and ``w_i >= 0`` on ``dims``: by KKT ``w`` is along ``n``
    with its negative one-sided components zeroed, so ``R* = c / |n+|``."""
    n = unit(normal).copy()
    n[list(dims)] = np.maximum(n[list(dims)], 0.0)
    return float(c / np.linalg.norm(n))


def folded_ellipsoid_r_star(e: Ellipsoid, dims) -> float:
    """``min |w|`` on the ellipsoid's surface with ``w_i >= 0`` on ``dims``, exactly: for each
    active set ``J`` (``w_J = 0``) the minimum on that section is +- the eigenvector of the
    section's quadratic form with the largest eigenvalue; keep the feasible ones."""
    d = len(e.axes)
    M = e.rotation @ np.diag(1.0 / e.axes ** 2) @ e.rotation.T
    best = math.inf
    for k in range(len(dims) + 1):
        for J in combinations(dims, k):
            Q = np.eye(d)[:, [i for i in range(d) if i not in J]]
            lam, vec = np.linalg.eigh(Q.T @ M @ Q)
            for sign in (1.0, -1.0):
                w = sign * (Q @ vec[:, -1]) / math.sqrt(lam[-1])
                if np.all(w[list(dims)] >= -1e-12):
                    best = min(best, float(np.linalg.norm(w)))
    return best


# ---------------------------------------------------------------- cases
@dataclass
class Case:
    """One instance: ``system`` (physical batch function) on ``space``, exact ``r_star``
    (normalised)."""

    name: str
    system: object
    space: DisturbanceSpace
    r_star: float

    def recovers(self, U) -> np.ndarray:
        """The system on normalised points (the space folds one-sided dimensions)."""
        return np.asarray(self.system(self.space.to_physical(np.asarray(U, dtype=float))), dtype=bool)


def _halfspace(d):
    def make(rng, name):
        normal = rng.standard_normal(d)
        c = rng.uniform(0.4, 0.6)
        return Case(name, HalfSpace(normal, c), space_of(d), c)
    return make


def _thin_ellipsoid(d, rng, rotated):
    axes = rng.uniform(1.5, 3.0, d)
    axes[rng.integers(d)] = rng.uniform(0.4, 0.6)
    return Ellipsoid(axes, random_rotation(d, rng) if rotated else None)


def _ellipsoid(d, rotated):
    def make(rng, name):
        e = _thin_ellipsoid(d, rng, rotated)
        return Case(name, e, space_of(d), float(e.axes.min()))
    return make


def _ball(d):
    def make(rng, name):
        r = rng.uniform(0.4, 0.6)
        return Case(name, Ellipsoid([r] * d), space_of(d), r)
    return make


def _fold_kink(d, declared=True):
    """Normal with a negative component on u0, folded: the minimum lies on u0 = 0 (a kink).
    ``declared``: u0 is a one-sided dimension of the space; otherwise the system folds itself."""
    def make(rng, name):
        n0 = rng.uniform(0.3, 0.6)
        n = np.concatenate([[-n0], math.sqrt(1 - n0 ** 2) * unit(rng.standard_normal(d - 1))])
        c = rng.uniform(0.4, 0.6) * math.sqrt(1 - n0 ** 2)  # R* = c / |n+| in [0.4, 0.6]
        r_star = folded_halfspace_r_star(n, c, [0])
        if declared:
            return Case(name, HalfSpace(n, c), space_of(d, [0]), r_star)
        return Case(name, Folded(HalfSpace(n, c), [0]), space_of(d), r_star)
    return make


def _fold_mirror(d):
    """Normal with a positive component on the one-sided u0: two mirror-image minima."""
    def make(rng, name):
        n = unit(rng.standard_normal(d))
        n[0] = abs(n[0]) + 0.3
        n = unit(n)
        c = rng.uniform(0.4, 0.6)
        return Case(name, HalfSpace(n, c), space_of(d, [0]), folded_halfspace_r_star(n, c, [0]))
    return make


def _fold_ellipsoid(d):
    def make(rng, name):
        e = _thin_ellipsoid(d, rng, True)
        return Case(name, e, space_of(d, [0, 1]), folded_ellipsoid_r_star(e, [0, 1]))
    return make


def _two_basins(d):
    def make(rng, name):
        n1 = unit(rng.standard_normal(d))
        n2 = unit(-n1 + 0.6 * unit(rng.standard_normal(d)))
        c1 = rng.uniform(0.4, 0.55)
        return Case(name, Union([HalfSpace(n1, c1), HalfSpace(n2, c1 + 0.05)]), space_of(d), c1)
    return make


def _star(rng) -> Star2D:
    terms = [(3, rng.uniform(0.08, 0.14), rng.uniform(0, 2 * math.pi)),
             (5, rng.uniform(0.03, 0.07), rng.uniform(0, 2 * math.pi)),
             (8, rng.uniform(0.01, 0.03), rng.uniform(0, 2 * math.pi))]
    return Star2D(rng.uniform(0.6, 0.7), terms)


def _star2d(rng, name):
    star = _star(rng)
    return Case(name, star, space_of(2), star.min_rho())


def _island2d(rng, name):
    star = _star(rng)
    r_wavy = star.min_rho()
    angle, s = rng.uniform(0, 2 * math.pi), 0.06
    near = r_wavy - rng.uniform(0.0, 0.04)  # the island's closest point, inside the wavy boundary
    centre = (near + s) * np.array([math.cos(angle), math.sin(angle)])
    return Case(name, Island2D(star, centre, s), space_of(2), min(r_wavy, near))


def _shell(d):
    """Half a thin shell (width 0.03, the half facing a random normal) at r0 in [0.25, 0.5]:
    the failing set touches no sphere beyond r0 + 0.03."""
    def make(rng, name):
        r0 = rng.uniform(0.25, 0.5)
        return Case(name, Shell(rng.standard_normal(d), r0, 0.03), space_of(d), r0)
    return make


def _fail_recover_fail(d):
    """Rays that fail, recover, fail: a half-shell band (width 0.05) at r0 in [0.25, 0.4] inside a
    half-space failing beyond c in [0.6, 0.8] (the outer set is found first)."""
    def make(rng, name):
        n = rng.standard_normal(d)
        r0 = rng.uniform(0.25, 0.4)
        return Case(name, Union([HalfSpace(n, rng.uniform(0.6, 0.8)), Shell(n, r0, 0.05)]), space_of(d), r0)
    return make


def _two_regions(d):
    """Two half-spaces in independent random directions, at 0.45 and 0.50."""
    def make(rng, name):
        return Case(name, Union([HalfSpace(rng.standard_normal(d), 0.45), HalfSpace(rng.standard_normal(d), 0.50)]),
                    space_of(d), 0.45)
    return make


def _cone(d):
    """A 10-degree failing cone beyond 0.4 (0.1 % of a sphere in d = 4: too thin for the default budget)."""
    def make(rng, name):
        return Case(name, Cone(rng.standard_normal(d), math.radians(10.0), 0.4), space_of(d), 0.4)
    return make


def _island(d):
    """A failing ball of radius 0.02 whose closest point is at r in [0.3, 0.6] (too small to hit)."""
    def make(rng, name):
        r, s = rng.uniform(0.3, 0.6), 0.02
        return Case(name, Island((r + s) * unit(rng.standard_normal(d)), s), space_of(d), r)
    return make


CASES = {
    "halfspace d=2": _halfspace(2),
    "halfspace d=4": _halfspace(4),
    "halfspace d=6": _halfspace(6),
    "halfspace d=8": _halfspace(8),
    "ellipsoid axis d=4": _ellipsoid(4, False),
    "ellipsoid rotated d=4": _ellipsoid(4, True),
    "ellipsoid rotated d=6": _ellipsoid(6, True),
    "ball d=4": _ball(4),
    "fold-kink d=4": _fold_kink(4),
    "kink undeclared d=4": _fold_kink(4, declared=False),
    "fold-mirror d=4": _fold_mirror(4),
    "fold ellipsoid d=4": _fold_ellipsoid(4),
    "two basins d=4": _two_basins(4),
    "star2d": _star2d,
    "island2d": _island2d,
    "shell d=2": _shell(2),
    "shell d=4": _shell(4),
    "shell d=6": _shell(6),
    "fail-recover-fail d=4": _fail_recover_fail(4),
    "fail-recover-fail d=6": _fail_recover_fail(6),
    "two regions d=7": _two_regions(7),
    "cone d=4": _cone(4),
    "island d=3": _island(3),
}
# the acceptance class: R* in [0.4, 0.6], a flat or thin-cap boundary, no fold
ACCEPTANCE = ("halfspace d=2", "halfspace d=4", "halfspace d=6", "ellipsoid axis d=4", "ellipsoid rotated d=4")


# failing sets that reach no outer sphere: the upper end within 0.01 and the statement true in >= 90 %
INTERIOR = ("shell d=2", "shell d=4", "shell d=6", "fail-recover-fail d=4", "fail-recover-fail d=6")
# failing sets too small for the default budget to hit: the statement printed must be true every time
UNHITTABLE = ("cone d=4", "island d=3")


# families drawn from another family's generator: the same instances, so rows compare in pairs
SAME_INSTANCES = {"kink undeclared d=4": "fold-kink d=4"}


def make_case(name: str, seed: int) -> Case:
    """Instance ``seed`` of the family ``name`` (its own generator, independent of the estimator's seed)."""
    key = SAME_INSTANCES.get(name, name)
    return CASES[name](np.random.default_rng([7919, zlib.crc32(key.encode()), seed]), name)
