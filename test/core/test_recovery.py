"""The recovery rule (one compiled step function for every system) against trajectories whose
outcome is known in closed form, through the Python trial loop; and the compiled ODE loop
against the Python loop on the same system."""

import numpy as np
import pytest

from robustness_ros.core.dynamics.attractors import Attractor
from robustness_ros.core.dynamics.loop import run_until_decided
from robustness_ros.core.dynamics.recovery import (
    FAR,
    NAN,
    RECOVERED,
    TIMEOUT,
    UNDECIDED,
    RecoveryRule,
    decide,
    reason,
)
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

DT = 0.01
ORIGIN = Attractor("fixed_point", ["x"], np.zeros((1, 1)))


class Flow:
    """A simulator stepped by an exact flow: ``flow(step, y) -> y`` (no integrator error);
    ``predicates`` are ``(y) -> bool`` tests, the first that fires is reported."""

    def __init__(self, y0, flow, predicates=(), track=lambda y: y):
        self.y = np.array(y0, dtype=float)
        self.flow, self.predicates, self.track = flow, predicates, track
        self.advances = 0
        self.recorded = []

    def observe(self):
        finite = bool(np.all(np.isfinite(self.y)))
        failure = next((j + 1 for j, test in enumerate(self.predicates) if finite and test(self.y)), 0)
        return np.ascontiguousarray(self.track(self.y), dtype=float), finite, failure

    def advance(self, step):
        self.y = self.flow(step, self.y)
        self.advances += 1

    def record(self, step):
        self.recorded.append((step, self.y.copy()))


def decay(step, y):
    """Exact flow of x' = -x over one step."""
    return y * np.exp(-DT)


def run(y0, flow, rule, attractor=ORIGIN, record_every=0, **kw):
    sim = Flow(y0, flow, **kw)
    out = run_until_decided(sim, rule, attractor, record=sim.record if record_every else None,
                            record_every=record_every or 1)
    return out, sim


def test_converged_step_matches_closed_form():
    eps, window = 1e-2, 20
    for x in (0.5, 2.0, -1.0):
        out, _ = run([x], decay, RecoveryRule(eps, window, max_steps=2000))
        first_inside = int(np.floor(np.log(abs(x) / eps) / DT)) + 1      # first k with |x| e^{-k dt} < eps
        assert out.code == RECOVERED and reason(out.code, ()) == ""
        assert out.steps == first_inside + window - 1


def test_timeout_when_the_horizon_runs_out():
    rule = RecoveryRule(1e-2, 20, max_steps=100)
    slow, _ = run([10.0], decay, rule)
    fast, _ = run([0.0], decay, rule)
    assert slow.code == TIMEOUT and reason(slow.code, ()) == "timeout" and slow.steps == 100
    assert fast.code == RECOVERED and fast.steps == 19


def test_predicates_and_nan_end_trials_early_with_their_reason():
    def grow(step, y):
        y = y * np.exp(DT)
        return np.where(np.abs(y) > 5.0, np.nan, y)      # blows up to NaN at |x| > 5

    rule = RecoveryRule(1e-2, 20, max_steps=1000)
    big = [lambda y: y[0] > 3.0]
    pos, sim = run([1.0], grow, rule, record_every=1, predicates=big)
    neg, _ = run([-1.0], grow, rule, predicates=big)
    assert reason(pos.code, ("too_big",)) == "too_big" and pos.steps == int(np.floor(np.log(3.0) / DT)) + 1
    assert neg.code == NAN and neg.steps == int(np.floor(np.log(5.0) / DT)) + 1
    # the record stops at the deciding step
    assert [k for k, _ in sim.recorded] == list(range(pos.steps + 1)) and sim.recorded[-1][1][0] > 3.0


def test_failure_wins_over_convergence_at_the_same_step():
    out, _ = run([0.0], decay, RecoveryRule(1.0, 1, max_steps=10), predicates=[lambda y: True])
    assert out.code != RECOVERED and reason(out.code, ("forbidden",)) == "forbidden" and out.steps == 0


def test_far_from_attractor_for_too_long():
    rule = RecoveryRule(1e-2, 5, max_steps=1000, far=(0.5, 30))
    stay = lambda step, y: y  # noqa: E731 - a system that never moves
    far, _ = run([1.0], stay, rule)
    near, _ = run([0.4], stay, rule)
    assert far.code == FAR and reason(far.code, ()) == "far_from_attractor" and far.steps == 29
    assert near.code == TIMEOUT


def test_a_trial_stops_advancing_at_its_deciding_step():
    rule = RecoveryRule(1e-2, 10, max_steps=2000)
    for x in (0.0, 1.0, 100.0):
        out, sim = run([x], decay, rule)
        assert sim.advances == out.steps


def test_window_counts_only_after_the_forcing_ended():
    sim = Flow([0.0], decay)
    out = run_until_decided(sim, RecoveryRule(1e-2, 10, max_steps=100), ORIGIN, converge_from=25)
    assert out.code == RECOVERED and out.steps == 25 + 10 - 1


def test_records_every_nth_step_and_the_deciding_one():
    out, sim = run([1.0], decay, RecoveryRule(1e-2, 20, max_steps=2000), record_every=7)
    steps = [k for k, _ in sim.recorded]
    assert steps == list(range(0, out.steps + 1, 7)) + ([out.steps] if out.steps % 7 else [])


def test_limit_cycle_convergence_is_phase_aligned():
    m = 50
    cycle = np.sin(2 * np.pi * np.arange(m) / m)[:, None]
    att = Attractor("limit_cycle", ["x"], cycle)

    def rotate(step, y):                    # the exact cycle flow, shifted by y's phase offset
        return np.array([np.sin(2 * np.pi * (step + 1 + y[1]) / m), y[1]])

    rule = RecoveryRule(1e-6, m, max_steps=300)
    in_phase, _ = run([0.0, 0.0], rotate, rule, attractor=att, track=lambda y: y[:1])
    shifted, _ = run([np.sin(2 * np.pi * 10 / m), 10.0], rotate, rule, attractor=att, track=lambda y: y[:1])
    assert in_phase.code == RECOVERED and in_phase.steps == m - 1
    assert shifted.code == TIMEOUT


def test_window_needs_consecutive_steps_and_a_non_finite_distance_is_outside():
    ref, angular = np.zeros((1, 1)), np.zeros(1, np.int64)
    params = RecoveryRule(0.1, 3, max_steps=100).params()
    tracked = np.arange(1)

    def codes(xs):
        out, inside, outside, last = [], 0, 0, np.inf
        for k, x in enumerate(xs):
            code, inside, outside, last = decide(k, np.array([x]), tracked, True, 0, ref, 0, angular, False, params,
                                                 0, inside, outside, last)
            out.append(code)
        return out

    assert codes([0.0, 0.0, 0.0]) == [UNDECIDED, UNDECIDED, RECOVERED]
    assert codes([0.0, 0.5, 0.0, 0.0, 0.0]) == [UNDECIDED] * 4 + [RECOVERED]
    assert codes([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]) == [UNDECIDED] * 5 + [RECOVERED]


@pytest.mark.parametrize("name", ["pendulum", "forced_pendulum", "van_der_pol", "van_der_pol_workspace"])
def test_compiled_ode_loop_decides_as_the_python_loop(name):
    """The compiled kernel and the Python trial loop run the same rule: on one ODE system,
    integrated by a numpy RK4 of the same right-hand side in the Python loop, every outcome
    and deciding step is the same."""
    s = build_system(load_experiment(name, {"attractor.phases": [0.0]}))  # the Python loop starts at phase 0
    u = np.random.default_rng(1).uniform(-1, 1, (16, s.space.dim))
    d = s.space.to_physical(u)
    compiled = s.run_batch(d)
    rule = RecoveryRule(s.experiment.attractor.eps, s.window_steps, s.max_steps)
    reasons = []

    def step(k, y):
        t, h, f = s.start_time + k * s.dt, s.dt, s.derivative
        k1 = f(t, y[None])[0]
        k2 = f(t + 0.5 * h, (y + 0.5 * h * k1)[None])[0]
        k3 = f(t + 0.5 * h, (y + 0.5 * h * k2)[None])[0]
        k4 = f(t + h, (y + h * k3)[None])[0]
        return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    for i in range(len(d)):
        y0 = s.start_state.copy()[None, :]
        s.apply_disturbance(y0, d[i:i + 1])
        preds = [lambda y, j=j: _predicate_code(s, y) == j for j in range(1, len(s.reasons) + 1)]
        out, _ = run(y0[0], step, rule, attractor=s.attractor, predicates=preds, track=lambda y: y[s.tracked_index])
        reasons.append((reason(out.code, s.reasons), out.steps))
    assert reasons == [(r.reason, round(r.sim_duration / s.dt)) for r in compiled]
    assert {r.recovered for r in compiled} == {True, False}


def _predicate_code(system, y):
    """The system's compiled predicates at one state (called directly: these systems'
    predicates do not depend on t)."""
    return int(type(system).predicates(0.0, np.ascontiguousarray(y, dtype=float), system.p))
