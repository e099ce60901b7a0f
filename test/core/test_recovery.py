"""Recovery evaluation of batches, against trajectories whose outcome is known in closed form."""

import numpy as np
import pytest

from robustness_ros.core.dynamics.attractors import Attractor
from robustness_ros.core.dynamics.recovery import FailurePredicate, RecoveryEvaluator, simulate_until_decided

DT = 0.01
ORIGIN = Attractor("fixed_point", ["x"], np.zeros((1, 1)))


def decay(step, y):
    """Exact flow of x' = -x over one step (no integrator error)."""
    return y * np.exp(-DT)


def test_converged_step_matches_closed_form():
    x0 = np.array([[0.5], [2.0], [-1.0]])
    eps, window = 1e-2, 20
    ev = RecoveryEvaluator(ORIGIN, eps, window, DT, max_steps=2000, batch=3)
    simulate_until_decided(decay, x0, ev, lambda y: y)
    out = ev.outcomes()
    for o, x in zip(out, x0[:, 0], strict=True):
        first_inside = int(np.floor(np.log(abs(x) / eps) / DT)) + 1      # first k with |x| e^{-k dt} < eps
        assert o.recovered and o.reason == ""
        assert o.steps == first_inside + window - 1
        assert o.sim_duration == pytest.approx(o.steps * DT)
        assert o.converged_step == o.steps


def test_timeout_when_the_horizon_runs_out():
    ev = RecoveryEvaluator(ORIGIN, 1e-2, 20, DT, max_steps=100, batch=2)
    simulate_until_decided(decay, np.array([[10.0], [0.0]]), ev, lambda y: y)
    slow, fast = ev.outcomes()
    assert not slow.recovered and slow.reason == "timeout" and slow.sim_duration == pytest.approx(1.0)
    assert fast.recovered and fast.steps == 19


def test_predicates_and_nan_end_trials_early_with_their_reason():
    def grow(step, y):
        y = y * np.exp(DT)
        y[np.abs(y[:, 0]) > 5.0, 0] = np.nan          # row 1 blows up to NaN at |x| > 5
        return y

    big = FailurePredicate("too_big", lambda t, y: y[:, 0] > 3.0)
    ev = RecoveryEvaluator(ORIGIN, 1e-2, 20, DT, max_steps=1000, batch=2, predicates=[big])
    history = simulate_until_decided(grow, np.array([[1.0], [-1.0]]), ev, lambda y: y, record=True)
    pos, neg = ev.outcomes()
    assert pos.reason == "too_big" and pos.steps == int(np.floor(np.log(3.0) / DT)) + 1
    assert neg.reason == "nan" and neg.steps == int(np.floor(np.log(5.0) / DT)) + 1
    assert neg.sim_duration < 1000 * DT
    # history stops at the deciding step, NaN afterwards
    assert np.isfinite(history[pos.steps, 0, 0]) and np.isnan(history[pos.steps + 1, 0, 0])


def test_failure_wins_over_convergence_at_the_same_step():
    always = FailurePredicate("forbidden", lambda t, y: np.ones(len(y), dtype=bool))
    ev = RecoveryEvaluator(ORIGIN, 1.0, 1, DT, max_steps=10, batch=1, predicates=[always])
    simulate_until_decided(decay, np.zeros((1, 1)), ev, lambda y: y)
    assert ev.outcomes()[0].reason == "forbidden"


def test_far_from_attractor_for_too_long():
    ev = RecoveryEvaluator(ORIGIN, 1e-2, 5, DT, max_steps=1000, batch=2, far=(0.5, 30))
    stay = lambda step, y: y  # noqa: E731 - a system that never moves
    simulate_until_decided(stay, np.array([[1.0], [0.4]]), ev, lambda y: y)
    far, near = ev.outcomes()
    assert far.reason == "far_from_attractor" and far.steps == 29
    assert near.reason == "timeout"


def test_decided_trials_are_dropped_from_the_batch():
    sizes = []

    def advance(step, y):
        sizes.append(len(y))
        return decay(step, y)

    x0 = np.array([[0.0], [1.0], [100.0]])
    ev = RecoveryEvaluator(ORIGIN, 1e-2, 10, DT, max_steps=2000, batch=3)
    simulate_until_decided(advance, x0, ev, lambda y: y)
    steps = [o.steps for o in ev.outcomes()]
    assert sizes[0] == 3 and sizes[-1] == 1
    assert len(sizes) == max(steps)
    assert sizes.count(3) == steps[0] and sizes.count(2) == steps[1] - steps[0]


def test_limit_cycle_convergence_is_phase_aligned():
    m = 50
    phase = np.arange(m)
    cycle = np.sin(2 * np.pi * phase / m)[:, None]
    att = Attractor("limit_cycle", ["x"], cycle)

    def rotate(step, y):                    # the exact cycle flow, shifted by y's phase offset
        return np.sin(2 * np.pi * (step + 1 + y[:, 1:2]) / m).repeat(2, axis=1) * [1, 0] + y * [0, 1]

    y0 = np.array([[0.0, 0.0], [np.sin(2 * np.pi * 10 / m), 10.0]])  # in phase / 10 steps ahead
    ev = RecoveryEvaluator(att, 1e-6, m, DT, max_steps=300, batch=2)
    simulate_until_decided(rotate, y0, ev, lambda y: y[:, :1])
    in_phase, shifted = ev.outcomes()
    assert in_phase.recovered and in_phase.steps == m - 1
    assert not shifted.recovered and shifted.reason == "timeout"
