"""The ``critical`` strategy against systems whose R* is known exactly.

Systems are built here (half-spaces, a rotated thin ellipsoid, a folded half-space): R* is
a closed form, so every check compares with the truth, never with a recorded run. What is
tested is what the result promises: the upper end is a simulated failure (certified), the
lower end a sphere whose uniform samples all recovered, the budgets, determinism for any
parallelism, cancellation, the corner cases and the failing-fraction profile.
"""

import math

import numpy as np
import pytest

from robustness_ros import Dimension, DisturbanceSpace, MinRadSettings, estimate_min_radius
from robustness_ros.core.evaluation import CallableSystemFactory, Evaluation, SerialPool
from robustness_ros.core.minrad.confidence import clopper_pearson_interval, geometric_interval
from robustness_ros.core.minrad.run import MinRadRun

CAP = 2 * 16 * 8  # the run's hard budget at the defaults: 2 * samples * iterations
REFINE_PHASES = ("ray", "normal", "step", "es")


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def space_of(d, scales=None, one_sided=()):
    """Physical bound ``scales[i]`` per dimension (``[0, s]`` on ``one_sided`` dimensions)."""
    scales = [1.0] * d if scales is None else scales
    return DisturbanceSpace([Dimension(f"x{i}", 0.0 if i in one_sided else -s, s) for i, s in enumerate(scales)])


class HalfSpace:
    """Fails iff ``(s / scale) . normal >= c`` (normalised coordinates ``s / scale``): R* = c."""

    def __init__(self, normal, c, scales=1.0):
        self.normal, self.c, self.scales = unit(normal), float(c), np.asarray(scales, dtype=float)

    def __call__(self, S):
        return (np.asarray(S, dtype=float) / self.scales) @ self.normal < self.c


class Ellipsoid:
    """Recovers inside the ellipsoid with semi-axes ``axes`` along the columns of ``rotation``: R* = min(axes)."""

    def __init__(self, axes, rotation):
        self.axes, self.rotation = np.asarray(axes, dtype=float), np.asarray(rotation, dtype=float)

    def __call__(self, S):
        return np.sum((np.asarray(S, dtype=float) @ self.rotation / self.axes) ** 2, axis=1) < 1.0


def rotation(d, rng):
    q, r = np.linalg.qr(rng.standard_normal((d, d)))
    return q * np.sign(np.diag(r))


HALFSPACE_4D = unit([0.3, -0.5, 0.7, 0.4])


def halfspace_4d(S):
    """Module level, so worker processes can import it: a 4-D half-space with R* = 0.45."""
    return np.asarray(S, dtype=float) @ HALFSPACE_4D < 0.45


def critical(system, space, **kw):
    return estimate_min_radius(batch=system, space=space, strategy="critical", **kw)


def halfspace_case(d, seed, c=0.45):
    return HalfSpace(np.random.default_rng([11, d, seed]).standard_normal(d), c), space_of(d), c


def thin_cap_case(seed):
    rng = np.random.default_rng([12, seed])
    return Ellipsoid([0.45, 1.5, 2.0, 2.5], rotation(4, rng)), space_of(4), 0.45


# ---------------------------------------------------------------- (a) accuracy on the acceptance class
@pytest.mark.parametrize("make", [lambda k: halfspace_case(6, k), thin_cap_case, lambda k: halfspace_case(2, k)],
                         ids=["halfspace-6d", "rotated-thin-cap-4d", "halfspace-2d"])
def test_brackets_r_star_on_the_acceptance_class(make):
    hits, sims = 0, []
    for seed in range(20):
        system, space, r_star = make(seed)
        res = critical(system, space, seed=seed)
        assert res.radius_upper >= r_star  # a simulated failure: never below R*
        hits += res.radius_upper - r_star <= 0.01 and res.radius <= r_star + 0.005
        sims.append(res.simulations)
    assert hits >= 18, hits
    assert np.mean(sims) <= CAP and max(sims) <= CAP


# ---------------------------------------------------------------- (b) the certificate
def test_upper_end_is_a_simulated_failure_in_physical_units():
    scales = [3.0, 0.5, 200.0, 1.0]  # physical bounds far apart: the point must be mapped back correctly
    system = HalfSpace([0.2, -0.6, 0.5, 0.3], 0.47, scales)
    res = critical(system, space_of(4, scales), seed=4)
    u = res.closest_failure_normalized
    assert res.certified and res.refinement == "converged"
    assert not system(res.closest_failure[None, :])[0]  # it really fails
    assert np.allclose(res.closest_failure, u * scales)
    assert np.linalg.norm(u) == pytest.approx(res.radius_upper, abs=1e-12) == res.closest_failure_norm
    assert np.allclose(res.critical_direction, u / np.linalg.norm(u))
    assert 0.47 <= res.radius_upper <= 0.47 + 0.01 and res.radius < res.radius_upper
    assert res.to_dict()["certified"] is True


# ---------------------------------------------------------------- (c) determinism
class ChunkedPool:
    """A simulated parallel pool: points run in chunks of ``workers`` (all of a chunk start
    together), the batch is decided by its lowest-index failure and the rest of the chunk
    is discarded, as ProcessPool does."""

    def __init__(self, pool, workers: int):
        self.pool, self.workers = pool, workers

    def evaluate(self, factory, S, *, parameters=None, record=False, on_result=None, should_stop=None,
                 stop_on_failure=True):
        out = Evaluation()
        for i in range(0, len(S), self.workers):
            ev = self.pool.evaluate(factory, S[i:i + self.workers], stop_on_failure=False)
            out.executed += len(ev.results)
            for r in ev.results:
                if on_result is not None:
                    on_result(len(out.results), r)
                out.results.append(r)
                if stop_on_failure and not r.recovered:
                    return out
        return out


def test_same_result_for_any_parallelism_and_seed_matters():
    space = space_of(4)
    kw = {"samples": 8, "iterations": 6, "seed": 3}
    one = critical(halfspace_4d, space, **kw).to_dict()
    two = critical(halfspace_4d, space, workers=2, **kw).to_dict()
    for res in (one, two):  # what a pool ran, discarded trials too: depends on the pool, not on minRad
        assert res.pop("simulations_total") >= res["simulations"]
    assert one == two
    settings = MinRadSettings(strategy="critical", **kw)
    with SerialPool() as pool:
        factory = CallableSystemFactory(space, batch=halfspace_4d)
        for workers in (3, 7):
            sim = MinRadRun(space, settings, factory).execute(ChunkedPool(pool, workers)).to_dict()
            assert sim.pop("simulations_total") >= sim["simulations"]
            assert sim == one
    other = critical(halfspace_4d, space, samples=8, iterations=6, seed=4).to_dict()
    assert other["closest_failure"] != one["closest_failure"]


# ---------------------------------------------------------------- (d) budgets
def test_hard_budget_cap_on_hard_cases():
    rng = np.random.default_rng(5)
    a, b = HalfSpace(rng.standard_normal(4), 0.5), HalfSpace(rng.standard_normal(4), 0.52)
    # two basins, a thin 6-D cap, small budgets: every run stays within 2 * samples * iterations
    cases = [(lambda S: a(S) & b(S), space_of(4)),
             (Ellipsoid([0.4, 3.0, 3.0, 3.0, 3.0, 3.0], rotation(6, rng)), space_of(6))]
    for system, space in cases:
        for samples, iterations in ((16, 8), (4, 6), (3, 4)):
            for seed in range(3):
                res = critical(system, space, samples=samples, iterations=iterations, seed=seed)
                assert res.simulations <= 2 * samples * iterations
                assert res.simulations == sum(h.samples_done for h in res.history)
                assert res.simulations == sum(res.phase_simulations.values())


def test_refine_budget_and_verify_samples_are_honoured():
    system, space, _ = thin_cap_case(1)
    for budget in (10, 30, 60):
        res = critical(system, space, seed=1, refine_budget=budget)
        assert sum(res.phase_simulations.get(p, 0) for p in REFINE_PHASES) <= budget
    system, space, _ = halfspace_case(4, 2)
    full = critical(system, space, seed=2)
    cheap = critical(system, space, seed=2, verify_samples=16)
    for res, n in ((full, 64), (cheap, 16)):  # 64 = 4 * samples, the default
        assert res.phase_simulations["verify"] == n == res.lower_samples
        assert res.radius == pytest.approx(res.radius_upper - res.resolution)
        assert res.failure_fraction_bound == pytest.approx(1 - 0.05 ** (1 / n))
    # same draws up to the verification sphere, which costs 48 fewer simulations
    assert cheap.radius_upper == full.radius_upper and full.simulations - cheap.simulations == 64 - 16


# ---------------------------------------------------------------- (e) cancellation
def test_cancel_mid_run_returns_partial_result_with_certified_upper_end():
    system, space, r_star = halfspace_case(4, 0)
    full = critical(system, space, seed=0)
    certified = 0
    for k in (1, 3, 8, 15):
        seen = []
        part = critical(system, space, seed=0, on_iteration=seen.append,
                        should_stop=lambda seen=seen, k=k: len(seen) >= k)
        assert part.cancelled and len(part.history) == k and part.history == full.history[:k]
        assert part.simulations < full.simulations
        if part.certified:  # the upper end of a partial run is still a simulated failure
            certified += 1
            assert not system(part.closest_failure[None, :])[0] and part.radius_upper >= r_star
            assert part.radius < part.radius_upper
    assert certified >= 2  # stops after the search found a failure, and inside the refinement


# ---------------------------------------------------------------- (f) corner cases
def test_nothing_fails_within_max_radius_is_statistical_not_certified():
    res = critical(lambda S: np.linalg.norm(S, axis=1) < 1.5, space_of(3), seed=0)
    assert not res.certified and res.closest_failure is None and res.critical_direction is None
    assert res.radius == res.radius_upper == res.max_radius == 1.0
    assert res.lower_samples == 16 * 8 == res.simulations - 1
    assert res.failure_fraction_bound == pytest.approx(1 - 0.05 ** (1 / 128))
    assert any("R* >= max_radius" in w for w in res.warnings)


def test_origin_fails_gives_zero():
    res = critical(lambda S: np.zeros(len(S), dtype=bool), space_of(3), seed=0)
    assert (res.radius, res.radius_upper, res.simulations) == (0.0, 0.0, 1)
    assert not res.origin_recovered and res.certified and any("does not recover" in w for w in res.warnings)


def test_refinement_status_is_reported_when_it_finds_nothing_closer():
    # a ball of radius 0.4999: the search's failure at |u| = 0.5 is already within the
    # resolution, so the refinement from it finds nothing closer; its status is still the run's
    ball = critical(lambda S: np.linalg.norm(S, axis=1) < 0.4999, space_of(2), seed=0)
    assert ball.refinement == "converged" and 0.4999 <= ball.radius_upper <= 0.4999 + ball.resolution
    # a refine_budget too small for the first ray search: the result must say so
    system, space, _ = halfspace_case(6, 0)
    starved = critical(system, space, seed=0, refine_budget=1)
    assert starved.phase_simulations["ray"] == 1
    assert starved.refinement == "budget" and any("refine_budget ran out" in w for w in starved.warnings)


def test_trial_records_follow_the_record_conventions():
    # TrialRecord (and the logged TrialOutcome) number the zero-disturbance check -1, as the
    # bisection loop does; every other trial carries the number of its batch's IterationRecord
    system, space, _ = halfspace_case(4, 1)
    trials, batches = [], []
    res = critical(system, space, seed=1, on_trial=trials.append, on_iteration=batches.append)
    assert [t.trial_id for t in trials] == list(range(res.simulations))
    assert (trials[0].iteration, trials[0].phase) == (-1, "origin") and np.all(trials[0].normalized == 0)
    by_batch = {b.iteration: b for b in batches}
    assert all(by_batch[t.iteration].phase == t.phase for t in trials[1:])
    assert sum(b.samples_done for b in batches[1:]) == len(trials) - 1 and batches == res.history


# ---------------------------------------------------------------- (g) one-sided dimension
def test_one_sided_dimension_folded_halfspace_with_a_kink():
    # the normal points to the negative side of the one-sided x0 (lower bound 0): after the
    # space folds x0 -> |x0| the closest failing point lies on x0 = 0, a V-shaped minimum
    hits = 0
    for seed in range(6):
        rng = np.random.default_rng([13, seed])
        n0 = rng.uniform(0.3, 0.6)
        normal = np.concatenate([[-n0], math.sqrt(1 - n0 ** 2) * unit(rng.standard_normal(3))])
        r_star = 0.5  # min |w| over w . n >= c, w0 >= 0: c / |n with n0 zeroed|
        system, space = HalfSpace(normal, r_star * math.sqrt(1 - n0 ** 2)), space_of(4, one_sided=[0])
        trials = []
        res = critical(system, space, seed=seed, on_trial=trials.append)
        assert all(t.normalized[0] >= 0 and t.disturbance[0] >= 0 for t in trials)  # points are sent folded
        assert res.radius_upper >= r_star
        hits += res.radius_upper - r_star <= 0.01 and res.radius <= r_star + 0.005
    assert hits >= 5, hits


# ---------------------------------------------------------------- (h) the profile
def test_profile_has_a_row_per_uniform_sphere_with_the_right_interval():
    system, space, _ = thin_cap_case(2)
    res = critical(system, space, seed=2)
    uniform = [h for h in res.history if h.phase in ("search", "verify")]
    spheres = sorted({(h.phase, round(h.radius, 9)) for h in uniform})  # a sphere's batches: one row
    assert sorted((row.phase, round(row.radius, 9)) for row in res.profile) == spheres
    assert sum(row.samples for row in res.profile) == sum(h.samples_done for h in uniform)
    assert any(row.failures for row in res.profile) and any(not row.failures for row in res.profile)
    for row in res.profile:
        assert row.p_low <= row.fraction <= row.p_high
        if row.failures:  # sampled until the first failure: the geometric interval
            assert row.failures == 1
            assert (row.p_low, row.p_high) == geometric_interval(row.samples, 0.95)
        else:
            assert (row.p_low, row.p_high) == clopper_pearson_interval(0, row.samples, 0.95)


@pytest.mark.parametrize("confidence", [0.9, 0.95])
def test_geometric_interval_closed_form_and_exact_coverage(confidence):
    tail = (1 - confidence) / 2
    for m in (1, 2, 7, 40):
        low, high = geometric_interval(m, confidence)
        assert 1 - (1 - low) ** m == pytest.approx(tail)  # P(N <= m | p = low)
        if m == 1:
            assert high == 1.0
        else:
            assert (1 - high) ** (m - 1) == pytest.approx(tail)  # P(N >= m | p = high)
    # brute force: for each p, sum the geometric pmf over every m whose interval misses p
    m = np.arange(1, 20001)
    ends = np.array([geometric_interval(int(k), confidence) for k in m])
    for p in (0.003, 0.02, 0.1, 0.37, 0.8, 0.99):
        pmf = p * (1 - p) ** (m - 1)
        assert pmf[ends[:, 0] > p].sum() <= tail + 1e-9 and pmf[ends[:, 1] < p].sum() <= tail + 1e-9
        assert pmf[(ends[:, 0] <= p) & (p <= ends[:, 1])].sum() >= confidence - 1e-9
