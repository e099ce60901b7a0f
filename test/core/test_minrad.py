"""minRad against ground truth: systems whose minimal radius is known in closed form.

An isotropic ball in normalised D fails at *every* point of any sphere beyond R*, so the
bracket must contain R* exactly, whatever the samples. An anisotropic ellipsoid fails only
in two small caps near R*: the seed's bisection misses them with few samples, the adaptive
strategy must not (checked over fixed seeds with an explicit success count).
"""

import threading

import numpy as np
import pytest

from robustness_ros import Dimension, DisturbanceSpace, MinRadError, MinRadSettings, estimate_min_radius
from robustness_ros.core.evaluation import CallableSystemFactory, SerialPool
from robustness_ros.core.minrad.run import MinRadRun
from robustness_ros.core.systems.analytic import AnalyticEllipsoid


def space_of(d, bounds=(3.0, 0.5, 200.0)):
    """A symmetric space with very different physical scales per dimension."""
    return DisturbanceSpace([Dimension(f"x{i}", -bounds[i % 3], bounds[i % 3]) for i in range(d)])


def ellipsoid(space, normalized_axes):
    """Recovers iff inside the ellipsoid with these normalised semi-axes (physical test)."""
    axes = np.asarray(normalized_axes) * np.array([d.upper for d in space.dimensions])
    return AnalyticEllipsoid(space, axes)


class Ball:
    """Picklable batch function: inside a normalised ball of radius r (physical test)."""

    def __init__(self, space, r):
        self.system = ellipsoid(space, [r] * space.dim)

    def __call__(self, S):
        return self.system._inside(S)

    def one(self, s):
        return bool(self.system._inside(s))


@pytest.mark.parametrize("strategy", ["bisection", "adaptive"])
@pytest.mark.parametrize("d", [2, 4, 6])
def test_ball_bracket_contains_exact_radius(d, strategy):
    r_star = 0.3719
    space = space_of(d)
    assert ellipsoid(space, [r_star] * d).exact_min_radius() == pytest.approx(r_star)
    for seed in (0, 1, 2):
        res = estimate_min_radius(batch=Ball(space, r_star), space=space, samples=8, iterations=9, seed=seed,
                                  strategy=strategy)
        assert res.radius <= r_star <= res.radius_upper
        assert res.radius_upper - res.radius == pytest.approx(2 * res.resolution)
        assert res.resolution == 2.0 ** -9
        assert res.closest_failure_norm == pytest.approx(res.radius_upper)
        assert not Ball(space, r_star).one(res.closest_failure)  # the reported failure really fails
        assert res.warnings == []


def test_asymmetric_and_one_sided_bounds_closed_form():
    space = DisturbanceSpace([Dimension("f", -100.0, 50.0), Dimension("h", 0.0, 2.0), Dimension("v", -1.0, 3.0)])
    system = AnalyticEllipsoid(space, [40.0, 1.5, 2.4])  # normalised: f 0.4/0.8, h 0.75, v 2.4/0.8
    assert system.exact_min_radius() == pytest.approx(0.4)
    res = estimate_min_radius(batch=lambda S: system._inside(S), space=space, samples=64, iterations=8, seed=0,
                              strategy="adaptive")
    assert res.radius - res.resolution <= 0.4 <= res.radius_upper


def anisotropic(d, r_star=0.47):
    space = space_of(d)
    return space, ellipsoid(space, [r_star] + [1.5] * (d - 1))


def test_anisotropic_cap_adaptive_finds_it_bisection_misses_it():
    # d = 4, R* = 0.47 with the other semi-axes 1.5: at R* + h the failing caps cover ~0.1 % of
    # the sphere, so 16 uniform samples per radius almost never see them (bisection success
    # over these seeds is measured ~0-10 %); the adaptive strategy measures ~97 % (bench_minrad).
    # Thresholds: 10 seeds, adaptive >= 8 successes, bisection <= 3.
    space, system = anisotropic(4)
    r_star = system.exact_min_radius()
    wins = {"bisection": 0, "adaptive": 0}
    for strategy in wins:
        for seed in range(10):
            res = estimate_min_radius(batch=system._inside, space=space, samples=16, iterations=8, seed=seed,
                                      strategy=strategy)
            h = res.resolution
            assert r_star <= res.radius_upper  # the upper bound is a real failure, always valid
            wins[strategy] += res.radius - h <= r_star
    assert wins["adaptive"] >= 8, wins
    assert wins["bisection"] <= 3, wins


def test_seeded_runs_reproduce_bit_for_bit():
    space, system = anisotropic(3)
    for strategy in ("bisection", "adaptive"):
        a = estimate_min_radius(batch=system._inside, space=space, samples=8, iterations=6, seed=5, strategy=strategy)
        b = estimate_min_radius(batch=system._inside, space=space, samples=8, iterations=6, seed=5, strategy=strategy)
        c = estimate_min_radius(batch=system._inside, space=space, samples=8, iterations=6, seed=6, strategy=strategy)
        assert a.to_dict() == b.to_dict()
        assert a.to_dict()["closest_failure"] != c.to_dict()["closest_failure"]


def recovers_anisotropic(s):
    """Module level so worker processes can import it."""
    return bool(np.sum((np.asarray(s) / np.array([0.47 * 3.0, 1.5 * 0.5, 1.5 * 200.0])) ** 2) <= 1.0)


@pytest.mark.parametrize("strategy", ["bisection", "adaptive"])
def test_one_and_two_workers_give_identical_results(strategy):
    space = space_of(3)
    kw = {"samples": 8, "iterations": 5, "seed": 3, "strategy": strategy}
    one = estimate_min_radius(recovers_anisotropic, space, **kw).to_dict()
    two = estimate_min_radius(recovers_anisotropic, space, workers=2, **kw).to_dict()
    assert two.pop("simulations_total") >= one.pop("simulations_total")
    assert one == two


def test_origin_that_fails_gives_zero_with_warning_after_one_simulation():
    res = estimate_min_radius(lambda s: False, space_of(2), samples=8, iterations=4)
    assert (res.radius, res.radius_upper, res.simulations) == (0.0, 0.0, 1)
    assert not res.origin_recovered and "does not recover" in res.warnings[0]


def test_everything_recovers_warns_r_star_at_least_max_radius():
    res = estimate_min_radius(lambda s: True, space_of(2), samples=8, iterations=4, max_radius=1.0,
                              strategy="bisection")
    assert res.radius == 1.0 and res.simulations == 1 + 8 and len(res.history) == 1
    assert any("R* >= max_radius" in w for w in res.warnings)
    assert res.failure_fraction_bound == pytest.approx(1 - 0.05 ** (1 / 8))


def test_monotonic_histories_warn():
    space = space_of(2)
    down = estimate_min_radius(batch=Ball(space, 0.001), space=space, samples=4, iterations=5, strategy="bisection")
    assert all(not h.all_recovered for h in down.history)
    assert any("only went down" in w for w in down.warnings)
    up = estimate_min_radius(batch=Ball(space, 0.999), space=space, samples=4, iterations=5, strategy="bisection")
    assert [h.all_recovered for h in up.history] == [False, True, True, True, True]
    assert any("only went up" in w for w in up.warnings)


def test_callbacks_see_every_counted_trial_in_order_and_cancel_returns_partial():
    space = space_of(2)
    trials, iterations = [], []
    res = estimate_min_radius(batch=Ball(space, 0.3), space=space, samples=8, iterations=6, seed=1,
                              strategy="bisection", on_trial=trials.append, on_iteration=iterations.append)
    assert [t.trial_id for t in trials] == list(range(res.simulations))
    assert trials[0].iteration == -1 and np.all(trials[0].disturbance == 0)
    assert [i.radius for i in iterations] == [h.radius for h in res.history]
    for t in trials[1:]:
        assert np.linalg.norm(t.normalized) == pytest.approx(t.radius)
        assert t.result.recovered == (t.radius <= 0.3)
    seen = []
    part = estimate_min_radius(batch=Ball(space, 0.3), space=space, samples=8, iterations=6, seed=1,
                               strategy="bisection", on_iteration=seen.append, should_stop=lambda: len(seen) >= 2)
    assert part.cancelled and len(part.history) == 2
    assert part.history == res.history[:2]
    stop = threading.Event()
    stop.set()
    early = estimate_min_radius(batch=Ball(space, 0.3), space=space, should_stop=stop)
    assert early.cancelled and early.simulations == 0 and early.history == []


def test_through_a_pool_factory_equals_the_public_api():
    space = space_of(2)
    with SerialPool() as pool:
        factory = CallableSystemFactory(space, batch=Ball(space, 0.3))
        res = MinRadRun(space, MinRadSettings(samples=8, iterations=6, seed=1), factory).execute(pool)
    assert res.to_dict() == estimate_min_radius(batch=Ball(space, 0.3), space=space, samples=8, iterations=6,
                                                seed=1).to_dict()


@pytest.mark.parametrize("kwargs, field", [
    ({"samples": 0}, "samples"), ({"iterations": -1}, "iterations"), ({"max_radius": float("inf")}, "max_radius"),
    ({"strategy": "magic"}, "strategy"), ({"seed": -3}, "seed"),
])
def test_invalid_settings_are_named(kwargs, field):
    with pytest.raises(MinRadError, match=f"^{field}:"):
        estimate_min_radius(lambda s: True, space_of(2), **kwargs)


def test_cancel_during_adaptive_centring_is_prompt_and_partial():
    space, system = anisotropic(6)
    trials = []
    res = estimate_min_radius(batch=system._inside, space=space, samples=8, iterations=8, seed=0,
                              strategy="adaptive", on_trial=trials.append, should_stop=lambda: len(trials) >= 20)
    assert res.cancelled
    assert res.simulations == len(trials) < 30  # stopped inside the first centring sweep (~125 probes)
