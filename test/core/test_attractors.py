"""Attractor detection and comparison against systems whose attractor is known exactly, and
the settling loop's fixed-point detection and polish (Python loop and compiled ODE kernel)."""

import numpy as np
import pytest

from robustness_ros.core.dynamics.attractors import (
    Attractor,
    check_expected,
    find_limit_cycle,
    rmse,
    wrap_angle,
)
from robustness_ros.core.dynamics.fixed_point import POLISH, FixedPointDetector, polished
from robustness_ros.core.dynamics.loop import settle_fixed_point
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system


def test_rmse_over_last_axis_broadcasts():
    a = np.array([[0.0, 0.0], [3.0, 4.0]])
    assert rmse(a, [0.0, 0.0]).tolist() == [0.0, pytest.approx(np.sqrt(12.5))]
    assert rmse([1.0, 1.0, 1.0], [0.0, 0.0, 0.0]) == pytest.approx(1.0)


def test_rmse_wraps_only_angular_coordinates():
    # theta = 2 pi is a different pendulum equilibrium unless the system says "angular"
    assert rmse([2 * np.pi, 0.0], [0.0, 0.0]) == pytest.approx(2 * np.pi / np.sqrt(2))
    assert rmse([2 * np.pi, 0.0], [0.0, 0.0], angular=[True, False]) == pytest.approx(0.0, abs=1e-12)
    assert wrap_angle(np.pi + 0.1) == pytest.approx(-np.pi + 0.1)


def test_fixed_point_detector_on_exponential_decay():
    # q = exp(-t): qd = -exp(-t), qdd = exp(-t); both first below eps at t* = ln(1/eps)
    dt, eps, window = 0.01, 1e-2, 50
    det = FixedPointDetector(eps, window)
    found = None
    for i in range(2000):
        t = i * dt
        if det.update(np.array([np.exp(-t)]), np.array([-np.exp(-t)]), np.array([np.exp(-t)])):
            found = i
            break
    first_quiet = int(np.ceil(np.log(1 / eps) / dt))
    assert found == det.step == first_quiet + window - 1
    assert det.state[0] == pytest.approx(np.exp(-found * dt))
    assert det.update(np.array([5.0]), np.array([5.0]), np.array([5.0]))  # stays found
    assert det.state[0] == pytest.approx(np.exp(-found * dt))


def test_fixed_point_detector_resets_window_on_motion():
    det = FixedPointDetector(0.1, 3)
    quiet, loud = np.zeros(1), np.ones(1)
    assert not det.update(quiet, quiet, quiet)
    assert not det.update(quiet, quiet, quiet)
    assert not det.update(quiet, loud, quiet)  # resets
    assert not det.update(quiet, quiet, quiet)
    assert not det.update(quiet, quiet, quiet)
    assert not det.update(quiet, quiet, loud)  # qdd counts too
    assert [det.update(quiet, quiet, quiet) for _ in range(3)] == [False, False, True]
    assert det.step == 8


def test_find_limit_cycle_after_transient():
    m, n0 = 20, 37
    t = np.arange(300)
    cycle = np.stack([np.sin(2 * np.pi * t / m), np.cos(2 * np.pi * t / m)], axis=1)
    transient = np.where(t < n0, 1.0, 0.0)[:, None] * np.array([[0.5, -0.3]])
    states = cycle + transient
    # states[n] ~ states[n + m] needs both n and n + m past the transient -> n = n0
    assert find_limit_cycle(states, m, 1e-6) == n0
    # a slowly decaying transient: first verified n where amplitude*|1 - e^{-m/tau}| < eps
    tau = 30.0
    decaying = cycle + np.exp(-t / tau)[:, None] * np.array([[1.0, 0.0]])
    n = find_limit_cycle(decaying, m, 1e-3)
    err = rmse(decaying[:-m], decaying[m:])
    assert np.all(err[n:n + m] < 1e-3) and not np.all(err[n - 1:n - 1 + m] < 1e-3)


def test_find_limit_cycle_rejects_wrong_period_and_short_records():
    t = np.arange(200)
    states = np.sin(2 * np.pi * t / 20)[:, None]
    assert find_limit_cycle(states, 15, 1e-3) is None
    assert find_limit_cycle(states[:39], 20, 1e-3) is None
    assert find_limit_cycle(states[:40], 20, 1e-3) == 0


def test_attractor_reference_is_phase_aligned():
    states = np.arange(10.0).reshape(5, 2)
    att = Attractor("limit_cycle", ["a", "b"], states)
    assert att.period_steps == 5
    assert att.reference(7).tolist() == [4.0, 5.0]
    assert att.reference(np.array([0, 5, 11])).tolist() == [[0, 1], [0, 1], [2, 3]]
    assert att.distance(6, [2.0, 3.0]) == pytest.approx(0.0)
    assert att.distance(0, [2.0, 3.0]) == pytest.approx(2.0)
    free = Attractor("limit_cycle", ["a", "b"], states, phase_free=True)
    assert free.distance(0, [2.0, 3.0]) == pytest.approx(0.0)


def test_attractor_rejects_inconsistent_shapes():
    with pytest.raises(ValueError, match="coordinates"):
        Attractor("fixed_point", ["a"], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="kind"):
        Attractor("chaos", ["a"], np.zeros((1, 1)))


def test_check_expected_flags_the_wrong_attractor():
    up = Attractor("fixed_point", ["z"], np.array([[1.0]]))
    assert check_expected(up, [1.05], 0.1) is None
    msg = check_expected(up, [-1.0], 0.1)
    assert msg is not None and "-1" in msg and "1." in msg and "tolerance" in msg
    cycle = Attractor("limit_cycle", ["z"], np.array([[0.9], [1.1]]))
    assert check_expected(cycle, [1.0], 0.01) is None     # mean over the period
    assert check_expected(cycle, [[0.9], [1.1]], 1e-9) is None
    assert check_expected(cycle, [[1.1], [0.9]], 0.1) is not None
    assert "coordinates" in check_expected(cycle, [1.0, 2.0], 0.1)


def test_phase_free_distance_on_a_long_cycle_is_the_nearest_state():
    m = 500
    phase = 2 * np.pi * np.arange(m) / m
    att = Attractor("limit_cycle", ["a", "b"], np.stack([2 * np.cos(phase), np.sin(phase)], 1), phase_free=True)
    x = np.random.default_rng(0).normal(size=(200, 2)) * 2
    brute = rmse(x[:, None, :], att.states).min(axis=1)
    np.testing.assert_array_equal(att.distance(0, x), brute)


def test_attractor_distance_takes_a_phase_per_state():
    states = np.arange(10.0).reshape(5, 2)
    att = Attractor("limit_cycle", ["a", "b"], states)
    x = np.array([[0.0, 1.0], [2.0, 3.0]])
    np.testing.assert_allclose(att.distance(np.array([0, 1]), x), [0.0, 0.0])
    np.testing.assert_allclose(att.distance(np.array([1, 0]), x), [2.0, 2.0])


def test_polish_needs_rate_and_change_below_a_fraction_of_eps():
    eps = 0.01
    small = np.full(2, 0.5 * POLISH * eps)
    assert polished(small, small, eps)
    assert not polished(small, small * 4, eps) and not polished(small * 4, small, eps)


def test_python_settling_loop_and_compiled_kernel_settle_the_same_pendulum():
    """Fixed-point detection and polish exist once: the Python loop (as the pybullet systems
    run it), stepping a numpy RK4 of the pendulum's right-hand side, finds the same step and
    the same state as the compiled ODE settling."""
    s = build_system(load_experiment("pendulum"))
    cfg = s.experiment.attractor
    y = s.initial_state().astype(float)
    state = {"y": y}
    f = s.derivative

    def rate():
        return f(0.0, state["y"][None])[0]

    def advance(k):
        y, h = state["y"], s.dt
        k1 = f(0.0, y[None])[0]
        k2 = f(0.0, (y + 0.5 * h * k1)[None])[0]
        k3 = f(0.0, (y + 0.5 * h * k2)[None])[0]
        k4 = f(0.0, (y + h * k3)[None])[0]
        state["y"] = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    found = settle_fixed_point(rate, advance, s.dt, cfg.eps, s.window_steps, s._settle_steps())
    assert found * s.dt == pytest.approx(s.attractor.found_at)
    np.testing.assert_array_equal(state["y"], s.start_state)
    r = rate()
    assert np.sqrt(np.mean(r * r)) < POLISH * cfg.eps
