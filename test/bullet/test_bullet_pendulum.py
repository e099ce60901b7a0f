"""The pybullet pendulum against ground truth: a fine-step RK4 integration of
m l^2 theta'' = -c theta' - m g l sin(theta) written here, the damped small-angle period,
and the ODE ``pendulum`` experiment's classification and minimal radius."""

import numpy as np
import pytest

from robustness_ros.core.evaluation import SerialPool
from robustness_ros.core.minrad.run import run_experiment_minrad
from robustness_ros.core.model.experiment import ExperimentError, load_experiment
from robustness_ros.core.systems import build_system

DT = 1.0 / 240.0


def rk4_pendulum(theta0, omega0, t_end, m=1.0, length=1.0, g=9.81, c=1.0, h=1e-4):
    """Reference solution: classic RK4 with a step 40x finer than the simulator's."""
    def f(y):
        return np.array([y[1], -c / (m * length**2) * y[1] - g / length * np.sin(y[0])])

    y = np.array([theta0, omega0], dtype=float)
    out = [y.copy()]
    for _ in range(round(t_end / h)):
        k1 = f(y)
        k2 = f(y + h / 2 * k1)
        k3 = f(y + h / 2 * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(y.copy())
    return np.array(out)


@pytest.fixture(scope="module")
def bullet():
    system = build_system(load_experiment("bullet_pendulum", {"system.dt": DT}))
    yield system
    system.close()


@pytest.fixture(scope="module")
def ode():
    return build_system(load_experiment("pendulum"))


def test_settles_hanging_down(bullet):
    assert bullet.attractor.coordinates == ["theta", "theta_dot"]
    assert np.abs(bullet.attractor.states[0]).max() < bullet.eps
    assert bullet.warnings == []
    assert bullet.run_trial(np.zeros(2)).recovered


def test_free_swing_matches_rk4(bullet):
    """A 1 rad release: the pybullet trajectory follows the fine RK4 one."""
    theta0 = bullet.attractor.states[0, 0] + 1.0
    result = bullet.run_trial(np.array([1.0, 0.0]), record=True)
    tr = result.trajectory
    ref = rk4_pendulum(theta0, bullet.attractor.states[0, 1], tr.t[-1])
    ref_theta = np.interp(tr.t, np.arange(len(ref)) * 1e-4, ref[:, 0])
    assert np.abs(tr.position[:, 0] - ref_theta).max() < 0.02
    assert result.recovered


def test_length_changes_the_damped_period():
    """Small swings: period 2 pi / sqrt(g/l - (c / 2 m l^2)^2) for l = 2 m, c = 0.5."""
    system = build_system(load_experiment("bullet_pendulum", {
        "system.dt": DT, "parameters.damping.default": 0.5, "parameters.length.default": 2.0, "log.decimation": 1,
        "system.settings.initial_angle": 0.0}))
    try:
        theta = system.run_trial(np.array([0.05, 0.0]), record=True).trajectory.position[:, 0]
        up = np.flatnonzero((theta[:-1] < 0) & (theta[1:] >= 0)) * DT
        measured = np.diff(up).mean()
        zeta = 0.5 / (2 * 1.0 * 2.0 ** 2)
        expected = 2 * np.pi / np.sqrt(9.81 / 2.0 - zeta ** 2)
        assert measured == pytest.approx(expected, rel=0.01)
    finally:
        system.close()


def test_over_the_top_fails_early(bullet):
    result = bullet.run_trial(np.array([3.0, 10.0]))
    assert not result.recovered and result.reason == "over_the_top"
    assert result.sim_duration < 1.0


def test_classification_agrees_with_the_ode_pendulum(bullet, ode):
    angles, velocities = np.linspace(-3.0, 3.0, 9), np.linspace(-10.0, 10.0, 11)
    grid = np.array([(a, v) for a in angles for v in velocities])
    ode_ok = np.array([r.recovered for r in ode.run_batch(grid)])
    bullet_ok = np.array([bullet.run_trial(p).recovered for p in grid])
    assert 0 < ode_ok.sum() < len(grid)               # the boundary crosses the grid
    assert (ode_ok != bullet_ok).sum() <= 2            # at most points on the boundary itself


def test_minimal_radius_agrees_with_the_ode_pendulum_and_repeats():
    kwargs = {"samples": 8, "iterations": 6, "seed": 3}
    pool = SerialPool()
    r_ode = run_experiment_minrad(load_experiment("pendulum"), pool, **kwargs)
    exp = load_experiment("bullet_pendulum", {"system.dt": DT})
    r_bullet = run_experiment_minrad(exp, pool, **kwargs)
    again = run_experiment_minrad(exp, pool, **kwargs)
    # same sphere samples (same seed): each bracket [radius, radius_upper] holds its own R*,
    # and the two R* differ by the integrator difference at the boundary (measured < 0.005
    # in normalised units, docs/bullet.md), so the brackets overlap up to that
    delta = 0.005
    assert max(r_ode.radius, r_bullet.radius) <= min(r_ode.radius_upper, r_bullet.radius_upper) + delta
    assert r_bullet.radius_upper - r_bullet.radius <= 2.0 ** (1 - kwargs["iterations"]) + 1e-12
    assert again.radius == r_bullet.radius
    assert [it.radius for it in again.history] == [it.radius for it in r_bullet.history]


@pytest.mark.parametrize("overrides, field", [
    ({"system.settings.damping": -1.0}, "system.settings.damping"),
    ({"system.settings.lenght": 1.0}, "system.settings"),
    ({"failure.max_angle": 0.0}, "failure.max_angle"),
    ({"disturbances.angle.kind": "push_x"}, r"disturbances\[0\]\.kind"),
])
def test_bad_settings_are_named(overrides, field):
    with pytest.raises(ExperimentError, match=field.replace("system.", r"system\.")):
        build_system(load_experiment("bullet_pendulum", overrides))


def test_the_twin_experiments_differ_only_in_the_simulator():
    """bullet_pendulum.yaml repeats pendulum.yaml so each reads alone; this keeps them in
    sync: the same disturbances, bounds, parameters, attractor and minRad settings."""
    import copy

    ode, bullet = (copy.deepcopy(load_experiment(n).raw) for n in ("pendulum", "bullet_pendulum"))
    for doc in (ode, bullet):
        for key in ("name", "description"):
            doc.pop(key)
        doc["system"].pop("type")
        doc["system"].pop("dt")
        doc["minrad"].pop("workers")
        doc["log"].pop("decimation")         # counts steps of each twin's own dt
    assert bullet == ode


def bullet_check(overrides):
    from robustness_ros.core.minrad.run import MinRadRun

    experiment = load_experiment("bullet_pendulum", {"attractor.stability_horizon": 20.0, **overrides})
    with SerialPool() as pool:
        return MinRadRun.from_request(experiment, log_mode="off").attractor_check(pool)


def test_the_attractor_check_probes_a_pybullet_system_by_contraction():
    """Hanging, a push decays with the envelope exp(-c t / (2 m l^2)) (c = 1: 0.5 / s), so the
    peak over (15, 20] s is about exp(-5) of the peak over (5, 10] s; balanced upright, it
    grows at sqrt(g / l) and the pendulum falls over: refused."""
    hanging = bullet_check({})
    assert hanging.method == "contraction" and hanging.stable, hanging.problem()
    ratios = [p.info["peaks"][3] / p.info["peaks"][1] for p in hanging.probes]
    assert all(np.exp(-5.0) / 2 < r < np.exp(-5.0) * 2 for r in ratios), ratios
    upright = bullet_check({"system.settings.initial_angle": float(np.pi), "attractor.expected": None,
                            "failure.max_angle": 20.0})
    assert upright.method == "contraction" and not upright.stable
    assert "not an attractor" in upright.problem()
