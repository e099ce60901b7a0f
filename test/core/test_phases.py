"""The phase a limit cycle is disturbed at (``attractor.phases``): each disturbance runs at
every listed phase and recovers only if it does at all of them, so minRad measures the minimum
of R* over the phases. Checked on a driven system whose R* depends on the phase in closed form
(test/ode_toys.py: DrivenRelaxation)."""

import numpy as np
import pytest

from robustness_ros.core.evaluation import SerialPool
from robustness_ros.core.minrad.run import run_experiment_minrad
from robustness_ros.core.model.experiment import ExperimentError, load_experiment, parse_experiment
from robustness_ros.core.systems import build_system

BOUND = 2.0


def experiment(phases=None):
    attractor = {"type": "limit_cycle", "period": 1.0, "eps": 1e-3, "window": 1.0, "settle_time": 20.0}
    if phases is not None:
        attractor["phases"] = phases
    return parse_experiment({
        "name": "driven_relaxation",
        "system": {"type": "test.ode_toys:DrivenRelaxation", "dt": 0.01, "t_max": 10.0},
        "attractor": attractor,
        "disturbances": [{"name": "x", "kind": "offset_x", "lower": -BOUND, "upper": BOUND},
                         {"name": "y", "kind": "offset_y", "lower": -BOUND, "upper": BOUND}],
        "minrad": {"samples": 16, "iterations": 8, "seed": 0},
    })


def exact_radius(system, phases):
    b = system.values["barrier"]
    return min((b - abs(system.cycle_x(f))) / BOUND for f in phases)


def minrad(phases):
    exp = experiment(phases)
    with SerialPool() as pool:
        return run_experiment_minrad(exp, pool), build_system(exp)


def test_the_settled_cycle_starts_each_phase_on_the_closed_form_cycle():
    s = build_system(experiment([0.0, 0.25, 0.5]))
    assert s.phase_fractions == [0.0, 0.25, 0.5]
    for f, (y, t0, ref) in zip(s.phase_fractions, s.phase_starts, strict=True):
        assert t0 % 1.0 == pytest.approx(f, abs=1e-9)
        assert y[0] == pytest.approx(s.cycle_x(f), abs=1e-6)
        assert ref[0, 0] == pytest.approx(y[0])       # the reference starts at that phase


def test_a_disturbance_fails_if_it_fails_at_any_phase_and_names_that_phase():
    s = build_system(experiment([0.0, 0.5]))
    b = s.values["barrier"]
    x0, x5 = s.cycle_x(0.0), s.cycle_x(0.5)
    assert x5 < x0 and abs(x5) > abs(x0)  # phase 0.5 is the closer one to a barrier (-b)
    d = -(b + 0.5 * (x0 + x5))                 # crosses -b from phase 0.5 only
    only_zero, both = (build_system(experiment(p)) for p in ([0.0], [0.0, 0.5]))
    assert only_zero.run_trial(np.array([d, 0.0])).recovered
    r = both.run_trial(np.array([d, 0.0]))
    assert not r.recovered and r.reason == "over_barrier" and r.info["phase"] == 0.5
    calm = both.run_trial(np.zeros(2))
    assert calm.recovered and calm.info["phase"] in (0.0, 0.5)


def test_minrad_over_a_set_of_phases_is_the_minimum_of_the_phases_radii():
    results = {}
    for phases in ([0.0], [0.5], [0.0, 0.5]):
        result, s = minrad(phases)
        exact = exact_radius(s, phases)
        # the certified upper end is a simulated failure: at or above R*, within the resolution
        assert exact - 1e-9 <= result.radius_upper <= exact + result.resolution + 1e-9, (phases, exact)
        assert result.radius <= exact + 1e-9
        results[tuple(phases)] = result.radius_upper
    r0, r5 = results[(0.0,)], results[(0.5,)]
    assert r0 - r5 > 0.1                       # the phase matters here: phase 0 alone overestimates R*
    assert results[(0.0, 0.5)] == pytest.approx(min(r0, r5), abs=2 ** -8)


@pytest.mark.parametrize("phases, match", [([1.0], "attractor.phases"), ([0.2, 0.2], "attractor.phases"),
                                           ([], "attractor.phases"), (["a"], "attractor.phases")])
def test_bad_phases_name_the_field(phases, match):
    with pytest.raises(ExperimentError, match=match):
        experiment(phases)


def test_a_fixed_point_has_phase_zero_only():
    with pytest.raises(ExperimentError, match=r"attractor.phases: a fixed_point has no phase"):
        load_experiment("pendulum", {"attractor.phases": [0.5]})
    assert load_experiment("pendulum").attractor.phases == (0.0,)
