"""The ``critical`` strategy on failing sets that do not reach the outer sphere.

A failing shell inside the recoverable set, rays that fail, recover and fail again, a failing
island too small to hit, two failing regions: R* is a closed form for each (built here, not
taken from the estimator), and the checks are what the result promises: the upper end is a
simulated failure within the resolution of R* (when it was found), the lower end's statements
are true for the sets that were sampled (the sphere at R_lo, the ball below it: their true
failing fractions, by Monte Carlo, are below the bounds printed), and nothing is claimed
beyond them ("R* >= max_radius" is never said).
"""

import numpy as np
import pytest

from robustness_ros import Dimension, DisturbanceSpace, estimate_min_radius
from robustness_ros.core.minrad.wording import result_lines

SEEDS = range(20)


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def space_of(d):
    return DisturbanceSpace([Dimension(f"x{i}", -1.0, 1.0) for i in range(d)])


def shell(normal, r0, width):
    """Fails iff ``r0 < |s| < r0 + width`` on the half facing ``normal``: R* = r0, and no
    sphere beyond ``r0 + width`` has a failing point."""
    n = unit(normal)

    def recovers(S):
        S = np.asarray(S, dtype=float)
        r = np.linalg.norm(S, axis=1)
        return ~((r > r0) & (r < r0 + width) & (S @ n > 0))
    return recovers


def union(*systems):
    return lambda S: np.logical_and.reduce([f(S) for f in systems])


def halfspace(normal, c):
    n = unit(normal)
    return lambda S: np.asarray(S, dtype=float) @ n < c


def island(centre, radius):
    centre = np.asarray(centre, dtype=float)
    return lambda S: np.linalg.norm(np.asarray(S, dtype=float) - centre, axis=1) >= radius


def sphere_fraction(system, d, radius, n=20_000, seed=1):
    g = np.random.default_rng(seed).standard_normal((n, d))
    return float(np.mean(~system(radius * g / np.linalg.norm(g, axis=1, keepdims=True))))


def ball_fraction(system, d, radius, n=20_000, seed=2):
    """The failing fraction of ``|u| < radius`` with radius and direction uniform (the sampled distribution)."""
    rng = np.random.default_rng(seed)
    g = rng.standard_normal((n, d))
    r = radius * rng.random(n)
    return float(np.mean(~system(r[:, None] * g / np.linalg.norm(g, axis=1, keepdims=True))))


def statements_true(system, d, res) -> bool:
    """Both statements of the lower end hold for the sets they name."""
    sphere_ok = res.failure_fraction_bound is None or \
        sphere_fraction(system, d, res.radius) <= res.failure_fraction_bound
    ball_ok = res.ball_failure_fraction_bound is None or \
        ball_fraction(system, d, res.ball_radius) <= res.ball_failure_fraction_bound
    return sphere_ok and ball_ok and not any("R* >=" in w for w in res.warnings)


def certificate_fails(system, res, r_star):
    if res.certified:
        assert not system(res.closest_failure[None, :])[0]
        assert res.radius_upper >= r_star - 1e-12


@pytest.mark.parametrize("d", [2, 4, 6])
def test_a_failing_shell_inside_the_ball_is_found_and_refined(d):
    hits = 0
    for seed in SEEDS:
        rng = np.random.default_rng([d, seed])
        r0 = rng.uniform(0.25, 0.5)
        system = shell(rng.standard_normal(d), r0, 0.03)
        res = estimate_min_radius(batch=system, space=space_of(d), seed=seed)
        certificate_fails(system, res, r0)
        assert res.simulations <= 2 * 16 * 8
        # missed, the ball's statement is false (the half-shell is 1.5 % of it, at the bound): counted together
        hits += res.certified and res.radius_upper - r0 <= 0.01 and statements_true(system, d, res)
    assert hits >= 16  # 80 % of 20 seeds (of 100: 92-97 %; without the interior search none is found)


def test_rays_that_fail_recover_and_fail_again_report_the_inner_set():
    d = 4
    hits = 0
    for seed in SEEDS:
        rng = np.random.default_rng([44, seed])
        n = rng.standard_normal(d)
        r0 = rng.uniform(0.25, 0.4)
        system = union(halfspace(n, rng.uniform(0.6, 0.8)), shell(n, r0, 0.05))
        res = estimate_min_radius(batch=system, space=space_of(d), seed=seed)
        certificate_fails(system, res, r0)
        hits += res.certified and res.radius_upper - r0 <= 0.01 and statements_true(system, d, res)
    assert hits >= 16


def test_an_island_too_small_to_hit_is_not_ruled_out_by_the_statement():
    """A failing ball of radius 0.02 at 0.45: usually missed; what is printed stays true."""
    d = 3
    for seed in range(10):
        centre = 0.47 * unit(np.random.default_rng(seed).standard_normal(d))
        system = island(centre, 0.02)
        res = estimate_min_radius(batch=system, space=space_of(d), seed=seed)
        certificate_fails(system, res, 0.45)
        assert statements_true(system, d, res)
        if not res.certified:
            assert any("R* is not measured" in w for w in res.warnings)
            text = " ".join(result_lines(res))
            assert "nothing certified" in text and "points of the ball |u| < 1" in text


def test_two_regions_are_named_with_the_closest_point_of_each():
    """Half-spaces at 0.45 and 0.50 in orthogonal directions: the warning lists both."""
    d = 3
    named = 0
    for seed in range(10):
        system = union(halfspace([1, 0, 0], 0.45), halfspace([0, 1, 0], 0.50))
        res = estimate_min_radius(batch=system, space=space_of(d), seed=seed)
        assert res.radius_upper == pytest.approx(0.45, abs=0.01)
        warning = [w for w in res.warnings if "separate regions" in w]
        if warning:
            named += 1
            radii = [float(x.split(" ")[0]) for x in warning[0].split("|u| = ")[1:]]
            assert radii == pytest.approx([0.45, 0.50], abs=0.01)  # the closest point of each, refined
    # the second region is seen only when a search failure lies outside the first one's half-space
    assert named >= 4


def test_one_region_gets_no_regions_warning():
    for seed in range(10):
        res = estimate_min_radius(batch=halfspace([0.3, -0.5, 0.7, 0.4], 0.5), space=space_of(4), seed=seed)
        assert not any("separate regions" in w for w in res.warnings)
        assert res.ball_samples > 0 and res.ball_radius == res.radius
