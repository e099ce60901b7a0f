"""The compiled ODE reference systems against ground truth computed independently:
closed forms (ellipsoid, mass-spring from rest, linear forced response, Van der Pol period),
a brute-force grid integrated separately in this file (pendulum), and trajectories against
a numpy RK4 of the same right-hand side."""

import numpy as np
import pytest

from robustness_ros.core.model.experiment import ExperimentError, load_experiment
from robustness_ros.core.model.system import BatchSystem
from robustness_ros.core.systems import build_system
from robustness_ros.core.systems.ode.compiled import kernels_for
from test.ode_toys import decay_rhs, no_predicates

ODE_EXPERIMENTS = ["mass_spring", "pendulum", "forced_pendulum", "van_der_pol", "van_der_pol_workspace", "ellipsoid",
                   "cloth"]
_BUILT = {}


def system(name, **overrides):
    """Build (and cache) an experiment's system; overrides are dotted paths."""
    key = (name, repr(sorted(overrides.items())))
    if key not in _BUILT:
        _BUILT[key] = build_system(load_experiment(name, overrides))
    return _BUILT[key]


def outcome(r):
    return (r.recovered, r.reason, r.sim_duration)


def rk4_step(f, t, y, dt):
    """One classical RK4 step in numpy (independent of the compiled kernel), ``y`` ``(n, s)``."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * dt, y + (0.5 * dt) * k1)
    k3 = f(t + 0.5 * dt, y + (0.5 * dt) * k2)
    k4 = f(t + dt, y + dt * k3)
    return y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate(f, t0, y0, dt, steps):
    """States after 0..steps numpy RK4 steps: ``(steps + 1, n, s)``."""
    out = [np.array(y0, dtype=float)]
    for k in range(steps):
        out.append(rk4_step(f, t0 + k * dt, out[-1], dt))
    return np.array(out)


# ---------------------------------------------------------------- every system


@pytest.mark.parametrize("name", ODE_EXPERIMENTS)
def test_undisturbed_recovers_and_huge_disturbance_fails_early(name):
    s = system(name)
    assert isinstance(s, BatchSystem)
    assert s.warnings == []
    calm = s.run_trial(np.zeros(s.space.dim))
    assert calm.recovered and calm.reason == ""
    assert calm.sim_duration == pytest.approx((s.window_steps - 1) * s.dt)
    huge = s.run_trial(s.space.to_physical(np.ones(s.space.dim)))
    if name == "cloth":  # the upright cloth is not toppled by D's largest push: it ends in a sustained flutter
        assert not huge.recovered and huge.reason == "timeout" and huge.sim_duration == pytest.approx(s.t_max)
    else:
        assert not huge.recovered and huge.reason not in ("", "timeout")
        assert huge.sim_duration < 0.5 * s.t_max


@pytest.mark.parametrize("name", ODE_EXPERIMENTS)
def test_batch_agrees_with_one_at_a_time_and_is_deterministic(name):
    s = system(name)
    u = np.random.default_rng(7).uniform(-1, 1, (12, s.space.dim))
    d = s.space.to_physical(u)
    batch = s.run_batch(d)
    assert [outcome(r) for r in batch] == [outcome(s.run_trial(x)) for x in d]
    assert [outcome(r) for r in s.run_batch(d)] == [outcome(r) for r in batch]
    assert {r.recovered for r in batch} == {True, False}       # the sample straddles the boundary


@pytest.mark.parametrize("decimation", [1, 7])
@pytest.mark.parametrize("name", ["pendulum", "forced_pendulum", "cloth", "ellipsoid"])
def test_recorded_trajectory_is_the_integration(name, decimation):
    s = system(name, **{"log.decimation": decimation})
    d = s.space.to_physical(np.full(s.space.dim, 0.4))
    r = s.run_trial(d, record=True)
    assert (r.recovered, r.reason, r.sim_duration) == outcome(s.run_trial(d))
    traj = r.trajectory
    steps = round(r.sim_duration / s.dt)
    expected_steps = list(range(0, steps + 1, decimation)) + ([steps] if steps % decimation else [])
    np.testing.assert_allclose(traj.t, np.array(expected_steps) * s.dt)      # every e-th step and the deciding one
    start, t0, _ = s.phase_starts[s.phase_fractions.index(r.info.get("phase", 0.0))]  # the phase reported
    y0 = start.copy()[None, :]
    s.apply_disturbance(y0, d[None, :])
    states = integrate(s.derivative, t0, y0, s.dt, steps)[expected_steps, 0]
    pos = [s.state_names.index(n) for n in s.position_names]
    np.testing.assert_allclose(traj.position, states[:, pos], rtol=0, atol=1e-12)
    if s.velocity_names is not None:
        vel = states[:, [s.state_names.index(n) for n in s.velocity_names]]
    else:
        vel = s.derivative(0.0, states)[:, pos]
    np.testing.assert_allclose(traj.velocity, vel, rtol=0, atol=1e-12)
    assert traj.names == s.position_names


def test_recording_stops_at_the_log_step_cap():
    s = system("pendulum", **{"log.decimation": 1, "log.max_steps": 10})
    r = s.run_trial(s.space.to_physical(np.full(s.space.dim, 0.4)), record=True)
    assert len(r.trajectory) == 10 and r.trajectory.t[-1] == pytest.approx(9 * s.dt)


# ---------------------------------------------------------------- pendulum


def test_pendulum_settles_hanging_still():
    s = system("pendulum")
    assert s.attractor.kind == "fixed_point"
    np.testing.assert_allclose(s.attractor.states[0], [0.0, 0.0], atol=2e-3)


def independent_pendulum(theta, omega, damping=1.0, length=1.0, g=9.81, h=5e-4, t_end=30.0):
    """Semi-implicit Euler at a 20x finer step, no early stopping: recovered iff the
    pendulum ends near theta = 0 (not at +-2 pi)."""
    theta, omega = theta.copy(), omega.copy()
    for _ in range(int(t_end / h)):
        omega += h * (-damping / length**2 * omega - g / length * np.sin(theta))
        theta += h * omega
    return np.abs(theta) < 1.0


@pytest.mark.parametrize("damping", [1.0, 0.6])
def test_pendulum_classification_matches_an_independent_brute_force_grid(damping):
    s = system("pendulum", **{"parameters.damping.default": damping})
    g = np.linspace(-1, 1, 31)
    u = np.array([(a, b) for a in g for b in g])
    d = s.space.to_physical(u)
    ours = np.array([r.recovered for r in s.run_batch(d)])
    truth = independent_pendulum(d[:, 0], d[:, 1], damping=damping)
    assert np.array_equal(ours, truth), u[ours != truth]
    assert 0 < truth.sum() < len(truth)


def test_pendulum_over_the_top_is_a_different_equilibrium():
    s = system("pendulum")
    # from hanging, 9 rad/s swings over the top (energy 40.5 J/kg > 2 g l = 19.6 J/kg plus damping losses)
    r = s.run_trial(np.array([0.0, 9.0]), record=True)
    assert not r.recovered and r.reason == "over_the_top"
    assert np.abs(r.trajectory.position[-1, 0]) > np.pi
    assert np.all(np.abs(r.trajectory.position[:-1, 0]) <= np.pi)


def test_pendulum_parameters_resettle_and_change_robustness():
    s = build_system(load_experiment("pendulum"))
    d = np.array([[0.0, 8.5]])
    assert not s.run_batch(d)[0].recovered
    s.set_parameters({"damping": 3.0, "length": 1.0})
    assert s.values["damping"] == 3.0 and s.run_batch(d)[0].recovered
    with pytest.raises(ExperimentError, match="damping"):
        s.set_parameters({"damping": 99.0})


def test_pendulum_impulse_kind_is_an_angular_velocity_jump():
    s = system("pendulum", **{"disturbances": [{"name": "J", "kind": "impulse", "lower": -10.0, "upper": 10.0}],
                              "system.settings.mass": 2.0})
    y = np.zeros((1, 2))
    s.apply_kind("impulse", y, np.array([4.0]), 0)
    assert y[0, 1] == pytest.approx(4.0 / (2.0 * 1.0**2))


# ---------------------------------------------------------------- forced pendulum


def test_forced_pendulum_cycle_matches_the_linear_forced_response():
    s = system("forced_pendulum")
    att = s.attractor
    m = round(1.0 / s.dt)
    assert att.kind == "limit_cycle" and att.period_steps == m
    w = 2 * np.pi / 1.0
    amplitude = 2.0 / np.hypot(9.81 - w**2, 1.0 * w)          # A / |k - I w^2 + i c w|, I = m l^2 = 1
    theta = att.states[:, 0]
    # the amplitude of a sinusoid sampled evenly over one period is sqrt(2) x its RMS (exactly)
    assert np.sqrt(2 * np.mean((theta - theta.mean()) ** 2)) == pytest.approx(amplitude, rel=5e-3)
    # phase-aligned: the reference at step k is the cycle state k steps after the trial start time,
    # and that start is the forcing's phase 0 (t = 0 mod T)
    assert s.start_time % 1.0 == pytest.approx(0.0, abs=1e-9)
    t = s.start_time + np.arange(m) * s.dt
    phase = np.arctan2(1.0 * w, 9.81 - w**2)
    np.testing.assert_allclose(theta, amplitude * np.cos(w * t - phase), atol=2e-3)


# ---------------------------------------------------------------- mass-spring


def test_mass_spring_from_rest_recovers_iff_inside_the_barrier():
    s = system("mass_spring")
    a, x_rest = s.values["barrier"], s.start_state[0]
    assert abs(x_rest) < 1e-6
    d = np.array([[a * 0.999, 0], [a * 1.001, 0], [-a * 0.999, 0], [-a * 1.001, 0]]) - [x_rest, 0]
    res = s.run_batch(d)
    assert [r.recovered for r in res] == [True, False, True, False]
    assert res[1].reason == "escaped" and res[1].sim_duration < 1.0


def test_mass_spring_energy_below_the_barrier_always_recovers():
    s = system("mass_spring")
    k, m, a = s.values["stiffness"], s.values["mass"], s.values["barrier"]
    rng = np.random.default_rng(3)
    x = rng.uniform(-a, a, 400)
    v = rng.uniform(-2, 2, 400)
    energy = 0.5 * m * v**2 + k * x**2 / 2 - k * x**4 / (4 * a**2)
    inside = energy < 0.999 * k * a**2 / 4
    res = s.run_batch(np.stack([x[inside], v[inside]], axis=1))
    assert inside.sum() > 100 and all(r.recovered for r in res)


# ---------------------------------------------------------------- Van der Pol


def test_van_der_pol_cycle_has_the_known_period_and_ignores_phase():
    s = system("van_der_pol_workspace")
    att = s.attractor
    assert att.phase_free
    assert att.info["period"] == pytest.approx(6.66329, abs=2e-3)   # mu = 1
    assert np.max(np.abs(att.states[:, 0])) == pytest.approx(2.0086, abs=5e-3)
    # a disturbance that moves the state to another point of the cycle recovers at once
    shift = att.states[att.period_steps // 3] - s.start_state
    r = s.run_trial(shift)
    assert r.recovered and r.sim_duration == pytest.approx((s.window_steps - 1) * s.dt)


def test_van_der_pol_states_near_the_origin_time_out():
    s = system("van_der_pol_workspace")
    r = s.run_trial(-s.start_state)                  # lands on the unstable origin
    assert not r.recovered and r.reason == "timeout" and r.sim_duration == pytest.approx(s.t_max)


def forward_cycle(mu, dt=2e-3, periods=12):
    """The forward Van der Pol cycle, numpy RK4 from (2, 0) (independent of the compiled
    kernel): the states of its last 2 pi x 3 seconds."""
    def f(y):
        return np.array([y[1], mu * (1.0 - y[0] ** 2) * y[1] - y[0]])

    y, n, keep, out = np.array([2.0, 0.0]), int(periods * 2 * np.pi / dt), int(3 * 2 * np.pi / dt), []
    for k in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        y = y + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + f(y + dt * k3))
        if k >= n - keep:
            out.append(y)
    return np.array(out)


def test_reversed_van_der_pol_basin_is_bounded_by_the_mirrored_cycle():
    """Inside the forward cycle mirrored x' -> -x' the time-reversed oscillator returns to the
    origin; just outside it runs away (diverged), never the workspace or the horizon."""
    s = system("van_der_pol")
    assert s.attractor.kind == "fixed_point" and np.allclose(s.start_state, 0.0)
    cycle = forward_cycle(1.0)[::50] * np.array([1.0, -1.0])
    inside, outside = s.run_batch(0.97 * cycle), s.run_batch(1.03 * cycle)
    assert all(r.recovered for r in inside)
    assert {r.reason for r in outside} == {"diverged"}


def test_reversed_van_der_pol_radius_is_the_distance_to_the_cycle():
    """minRad (the experiment's defaults, seed 0) brackets the smallest normalised radius of
    the cycle, computed from the forward oscillator, within its resolution."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import run_experiment_minrad

    exp = load_experiment("van_der_pol")
    bounds = np.array([d.upper for d in exp.space.dimensions])
    exact = float(np.min(np.linalg.norm(forward_cycle(1.0) / bounds, axis=1)))
    assert exact == pytest.approx(0.5106, abs=1e-3)
    with SerialPool() as pool:
        result = run_experiment_minrad(exp, pool)
    assert result.certified and system("van_der_pol").run_trial(result.closest_failure).reason == "diverged"
    assert exact - 1e-3 <= result.radius_upper <= exact + result.resolution
    assert result.radius <= exact + 1e-3


# ---------------------------------------------------------------- ellipsoid


def ellipsoid(dim, bounds, **settings):
    dims = [{"name": f"x{i + 1}", "kind": "initial_offset", "lower": -b, "upper": b} for i, b in enumerate(bounds)]
    overrides = {"disturbances": dims, "system.settings.dim": dim,
                 "attractor.expected": [0.0] * dim, "parameters": None}
    overrides.update({f"system.settings.{k}": v for k, v in settings.items()})
    return build_system(load_experiment("ellipsoid", overrides))


@pytest.mark.parametrize("dim", [1, 2, 5])
def test_ellipsoid_classification_matches_the_closed_form_boundary(dim):
    axes = [0.5 + 0.3 * i for i in range(dim)]
    s = ellipsoid(dim, [1.0] * dim, axes=axes)
    rng = np.random.default_rng(dim)
    directions = rng.normal(size=(20, dim))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    boundary = 1.0 / np.sqrt(((directions / np.array(axes)) ** 2).sum(axis=1))   # s(r u) = 1
    inside = s.run_batch(directions * (boundary * 0.995)[:, None])
    outside = s.run_batch(directions * (boundary * 1.005)[:, None])
    assert all(r.recovered for r in inside)
    assert all(r.reason == "diverged" for r in outside)
    assert s.exact_min_radius() == pytest.approx(min(axes))


def test_ellipsoid_shape_parameter_has_the_known_robust_optimum():
    s = build_system(load_experiment("ellipsoid"))
    for shape in (0.4, 2 / 3, 1.0, 1.5):
        s.set_parameters({"shape": shape})
        assert s.exact_min_radius() == pytest.approx(min(shape, (2 - shape) / 2))
        r = s.exact_min_radius()
        # along the limiting axis, just inside recovers and just outside fails
        axis = 0 if shape <= 2 / 3 else 1
        u = np.zeros((2, 2))
        u[:, axis] = [r * 0.995, r * 1.005]
        assert [x.recovered for x in s.run_batch(s.space.to_physical(u))] == [True, False]
    grid = np.linspace(0.2, 1.8, 161)
    assert grid[np.argmax(np.minimum(grid, (2 - grid) / 2))] == pytest.approx(2 / 3, abs=0.01)


# ---------------------------------------------------------------- cloth


def test_cloth_stands_up_on_its_vertical_drive_cycle():
    s = system("cloth")
    att = s.attractor
    assert att.kind == "limit_cycle" and att.period_steps == round(0.025 / s.dt)
    z = att.states[:, 2::3]
    assert np.all(z > 0.25) and s.warnings == []
    # the free edge follows the bar's vertical drive (9 mm) with the drive period
    assert z[:, 0].max() - z[:, 0].min() > 0.01


def test_undriven_upright_cloth_falls_and_the_driven_one_does_not():
    """Kapitza: without the drive a push of 1 mm/s topples the upright cloth; with it the
    same push dies out."""
    push = np.array([1e-3, 0.0])
    calm = build_system(load_experiment("cloth", {"system.settings.drive_vertical": 0.0, "parameters": None}))
    assert calm.run_trial(push).reason == "flipped"
    assert system("cloth").run_trial(push).recovered


def test_cloth_settled_hanging_is_flagged():
    s = system("cloth", **{"system.settings.start": "down"})
    assert np.all(s.attractor.states[:, 2::3] < -0.25)
    assert len(s.warnings) == 1
    assert "not the expected one" in s.warnings[0] and "0.3" in s.warnings[0]


def test_rk4_is_fourth_order():
    kernels = kernels_for(decay_rhs, no_predicates, "decay")
    p = np.array([1.0])
    errors = [abs(kernels.integrate(np.ones(1), p, 0.0, h, 1)[1, 0] - np.exp(-h)) for h in (0.1, 0.05)]
    assert errors[0] / errors[1] == pytest.approx(32, rel=0.1)    # local error O(h^5)
    numpy_step = rk4_step(lambda t, y: -y, 0.0, np.ones((1, 1)), 0.1)[0, 0]
    assert kernels.integrate(np.ones(1), p, 0.0, 0.1, 1)[1, 0] == numpy_step     # same operations, same bits


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize("overrides, field", [
    ({"system.settings.length": -1.0}, "system.settings.length"),
    ({"system.settings.lenght": 1.0}, "system.settings"),
    ({"system.settings.mass": "heavy"}, "system.settings.mass"),
    ({"disturbances": [{"name": "p", "kind": "push_x", "lower": -1.0, "upper": 1.0}]}, r"disturbances\[0\].kind"),
    ({"failure.max_angel": 3.0}, "failure"),
    ({"failure.max_angle": 0.0}, "failure.max_angle"),
    ({"parameters": [{"name": "colour", "lower": 0.0, "upper": 1.0}]}, r"parameters\[0\].name"),
    ({"attractor.coordinates": ["phi"]}, "attractor.coordinates"),
    ({"attractor.expected": [0.0]}, "attractor.expected"),
    ({"attractor.type": "limit_cycle", "attractor.period": 1.0}, "attractor.type"),
    ({"attractor.settle_time": 0.5}, "attractor.settle_time"),
])
def test_bad_pendulum_experiments_name_the_field(overrides, field):
    with pytest.raises(ExperimentError, match=field):
        build_system(load_experiment("pendulum", overrides))


@pytest.mark.parametrize("name, overrides, field", [
    ("cloth", {"system.settings.start": "sideways"}, "system.settings.start"),
    ("cloth", {"system.settings.rows": 1}, "system.settings.rows"),
    ("ellipsoid", {"system.settings.dim": 1}, "system.settings.dim"),
    ("ellipsoid", {"failure.divergence": 0.5}, "failure.divergence"),
    ("ellipsoid", {"system.settings.axes": [1.0, -2.0]}, "system.settings.axes"),
    ("mass_spring", {"disturbances": [{"name": "a", "kind": "initial_angle", "lower": -1.0, "upper": 1.0}]},
     r"disturbances\[0\].kind"),
    ("van_der_pol", {"system.settings.mu": 0.0}, "system.settings.mu"),
])
def test_bad_settings_of_other_systems_name_the_field(name, overrides, field):
    with pytest.raises(ExperimentError, match=field):
        build_system(load_experiment(name, overrides))
