"""Each ODE experiment's time step was chosen by measurement (bench/dt_study.py: the largest
dt whose labels match a dt 0.001 reference on 100 x 100 grids, at the default design and at
the corners of P; docs/ode_systems.md). This keeps that check on a coarse grid: the configured
dt gives the labels of a finer step (``system.refine``) at the defaults and at the corner that
limited the choice."""

import numpy as np
import pytest

from robustness_ros.core.analysis.brute_force import grid_axes
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

# experiment -> (grid nodes per dimension, refine factor of the reference, the limiting corner of P)
CASES = {
    "pendulum": (21, 20, {"damping": 3.0, "length": 0.5}),
    "forced_pendulum": (21, 20, None),
    "van_der_pol": (15, 10, {"mu": 3.0}),
    "van_der_pol_workspace": (15, 10, {"mu": 0.2}),
    "mass_spring": (21, 20, {"stiffness": 1.0, "damping": 2.0}),
    "ellipsoid": (21, 20, None),
    "cloth": (7, 2, {"drive_vertical": 0.008, "drag": 0.05}),
}


def labels(name, refine, point, res):
    system = build_system(load_experiment(name, {"system.refine": refine}))
    if point:
        system.set_parameters({**system.experiment.parameters.defaults(), **point})
    u0, u1 = grid_axes(system.space, res)
    nodes = system.space.to_physical(np.array([[a, b] for a in u0 for b in u1]))
    results = system.run_batch(nodes)
    late_from = system.t_max - system.experiment.attractor.window - 1e-9
    late = np.array([r.reason == "timeout" or (r.recovered and r.sim_duration >= late_from) for r in results])
    return np.array([r.reason or "recovered" for r in results]), late, system.dt


@pytest.mark.parametrize("name", list(CASES))
def test_configured_dt_gives_the_labels_of_a_finer_step(name):
    res, refine, corner = CASES[name]
    for point in [None] + ([corner] if corner else []):
        coarse, coarse_late, dt = labels(name, 1, point, res)
        fine, fine_late, fine_dt = labels(name, refine, point, res)
        assert fine_dt == pytest.approx(dt / refine)
        # both late, or a timeout against a failure (neither recovers): decided by the horizon
        horizon = (coarse_late & fine_late) | ((coarse == "timeout") & (fine != "recovered")) \
            | ((fine == "timeout") & (coarse != "recovered"))
        differ = (coarse != fine) & ~horizon
        assert not differ.any(), (name, point, dt, list(zip(coarse[differ], fine[differ], strict=True)))
        assert len(set(coarse)) > 1                                # the grid straddles the boundary


def test_refine_divides_the_step_and_keeps_every_multiple():
    exp = load_experiment("forced_pendulum", {"system.refine": 4})
    base = load_experiment("forced_pendulum")
    assert exp.system.dt == pytest.approx(base.system.dt / 4) and exp.system.refine == 4
    assert build_system(exp).attractor.period_steps == 4 * build_system(base).attractor.period_steps


@pytest.mark.parametrize("name, old_dt", [("pendulum", 0.01), ("mass_spring", 0.01), ("ellipsoid", 0.01),
                                          ("forced_pendulum", 0.01)])
def test_minrad_at_the_defaults_is_the_same_at_the_old_dt(name, old_dt):
    """The measured step changes no radius: minRad (the experiment's defaults, seed 0) gives the
    same bracket and closest failure at the configured dt as at the old dt 0.01 (through
    system.refine; the forced pendulum with its phase 0 pinned to the forcing)."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import run_experiment_minrad

    new = load_experiment(name)
    refine = round(new.system.dt / old_dt)
    old = load_experiment(name, {"system.refine": refine})
    assert old.system.dt == pytest.approx(old_dt)
    with SerialPool() as pool:
        a, b = (run_experiment_minrad(e, pool) for e in (new, old))
    assert (a.radius, a.radius_upper) == (b.radius, b.radius_upper)
    np.testing.assert_allclose(a.closest_failure, b.closest_failure)
