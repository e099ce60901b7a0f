"""Brute-force grid against the closed form, and its plot."""

import functools

import numpy as np
import pytest

from robustness_ros import Dimension, DisturbanceSpace, estimate_min_radius
from robustness_ros.core.analysis.brute_force import grid_map
from robustness_ros.core.analysis.plots import plot_grid, radius_curve
from robustness_ros.core.evaluation import CallableSystemFactory, SerialPool
from robustness_ros.core.model.spaces import SpaceError
from robustness_ros.core.systems.analytic import AnalyticEllipsoid

SPACE = DisturbanceSpace([Dimension("push", -200.0, 100.0, unit="N"), Dimension("drop", 0.0, 0.5, unit="m")])
SYSTEM = AnalyticEllipsoid(SPACE, [60.0, 0.3])  # normalised: push 0.3 (neg) / 0.6 (pos), drop 0.6 -> R* = 0.3


def test_every_node_matches_the_closed_form(tmp_path):
    with SerialPool() as pool:
        evaluate = functools.partial(pool.evaluate, CallableSystemFactory(SPACE, batch=SYSTEM._inside))
        grid = grid_map(evaluate, SPACE, 21)
    u0, u1 = grid.normalized_axes
    assert u0[0] == -1 and u1[0] == 0  # the one-sided drop height starts at 0
    s0, s1 = grid.physical_axes
    assert (s0[0], s0[-1], s1[-1]) == (-200.0, 100.0, 0.5)
    want = (s0[:, None] / 60.0) ** 2 + (s1[None, :] / 0.3) ** 2 <= 1.0
    assert np.array_equal(grid.recovered, want)
    assert grid.simulations == 21 * 21
    assert grid.closest_failure_norm >= SYSTEM.exact_min_radius() == pytest.approx(0.3)
    res = estimate_min_radius(batch=SYSTEM._inside, space=SPACE, samples=16, iterations=6, seed=0)
    png = plot_grid(grid, tmp_path / "map.png", res)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_radius_curve_is_the_normalised_circle_in_physical_units():
    pts = radius_curve(SPACE, 0.5, n=73)
    np.testing.assert_allclose(np.linalg.norm(SPACE.to_normalized(pts), axis=1), 0.5)
    assert pts[:, 0].min() == pytest.approx(-100.0) and pts[:, 0].max() == pytest.approx(50.0)


def test_grid_needs_two_dimensions_and_a_resolution():
    three = DisturbanceSpace([Dimension(n, -1, 1) for n in "abc"])
    with pytest.raises(SpaceError, match="2-D"):
        grid_map(None, three, 5)
    with pytest.raises(SpaceError, match="resolution"):
        grid_map(None, SPACE, 1)
