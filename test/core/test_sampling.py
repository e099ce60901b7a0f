"""Sphere sampling: on the sphere, uniform (checked by moments), seeded, low-discrepancy option."""

import numpy as np
import pytest

from robustness_ros.core.minrad.confidence import binomial_cdf, clopper_pearson_interval, clopper_pearson_upper
from robustness_ros.core.minrad.sampling import directions_near, halton, sphere_points


@pytest.mark.parametrize("method", ["random", "halton"])
@pytest.mark.parametrize("d", [1, 2, 5])
def test_points_lie_on_the_sphere_and_reproduce(method, d):
    a = sphere_points(500, d, 0.7, np.random.default_rng(3), method)
    b = sphere_points(500, d, 0.7, np.random.default_rng(3), method)
    assert a.shape == (500, d)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 0.7, rtol=1e-12)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, sphere_points(500, d, 0.7, np.random.default_rng(4), method))


@pytest.mark.parametrize("method", ["random", "halton"])
def test_uniform_on_the_sphere_by_moments(method):
    # uniform on S^(d-1): E[u] = 0, E[u u^T] = I / d; 4000 points give standard errors ~0.01
    d = 4
    u = sphere_points(4000, d, 1.0, np.random.default_rng(0), method)
    assert np.abs(u.mean(axis=0)).max() < 0.05
    assert np.abs(u.T @ u / len(u) - np.eye(d) / d).max() < 0.03


def test_halton_covers_more_evenly_than_random():
    # discrepancy proxy: the largest empty gap between sorted angles on the circle
    def max_gap(p):
        a = np.sort(np.arctan2(p[:, 1], p[:, 0]))
        return np.max(np.diff(np.concatenate([a, [a[0] + 2 * np.pi]])))
    gaps = {m: np.mean([max_gap(sphere_points(64, 2, 1.0, np.random.default_rng(s), m)) for s in range(20)])
            for m in ("random", "halton")}
    assert gaps["halton"] < 0.6 * gaps["random"]


def test_halton_sequence_known_values():
    np.testing.assert_allclose(halton(4, 2), [[0.5, 1 / 3], [0.25, 2 / 3], [0.75, 1 / 9], [0.125, 4 / 9]])


def test_directions_near_are_unit_and_close():
    v = np.array([1.0, 0.0, 0.0])
    pts = directions_near(v, 0.1, 200, np.random.default_rng(0))
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), 1.0)
    angles = np.arccos(np.clip(pts @ v, -1, 1))
    assert 0.05 < np.sqrt(np.mean(angles ** 2)) < 0.15


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="unknown sampling method 'sobol'"):
        sphere_points(3, 2, 1.0, np.random.default_rng(0), "sobol")
    with pytest.raises(ValueError, match="numpy.random.Generator"):
        sphere_points(3, 2, 1.0)
    with pytest.raises(ValueError, match="dimension"):
        sphere_points(3, 0, 1.0, np.random.default_rng(0))


def test_clopper_pearson_against_closed_form_and_tables():
    for n in (1, 10, 100):
        assert clopper_pearson_upper(0, n) == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-12)
    assert clopper_pearson_upper(0, 100) == pytest.approx(3 / 100, rel=0.02)  # rule of three
    lo, hi = clopper_pearson_interval(1, 10, 0.95)  # textbook: 0.0025, 0.4450
    assert lo == pytest.approx(0.00253, abs=5e-5) and hi == pytest.approx(0.4450, abs=5e-4)
    p = clopper_pearson_upper(7, 50, 0.9)
    assert binomial_cdf(7, 50, p) == pytest.approx(0.1, abs=1e-9)
    assert clopper_pearson_upper(5, 5) == 1.0
    with pytest.raises(ValueError, match="k"):
        clopper_pearson_upper(6, 5)
