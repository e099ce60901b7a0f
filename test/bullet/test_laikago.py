"""Laikago in a real pybullet world: settling, recovery (upright and at rest in any stance),
early failure, restoreState determinism, PD gains in SI units, parameters changing the
dynamics, disturbance physics (a drop over height and pitch is two dimensions), validation."""

import copy
import math

import numpy as np
import pybullet
import pytest

from robustness_ros.core.model.experiment import ExperimentError, load_experiment, parse_experiment
from robustness_ros.core.systems import build_system, check_system

FALLS = {"pitch", "roll", "base_height", "non_foot_contact"}


@pytest.fixture(scope="module")
def push():
    system = build_system(load_experiment("laikago_push"))
    yield system
    system.close()


def experiment_with(name, dimensions=None, **overrides):
    """An experiment from config/ with overrides and, optionally, other disturbance dimensions."""
    exp = load_experiment(name, overrides)
    if dimensions is None:
        return exp
    doc = copy.deepcopy(exp.raw)
    doc["disturbances"] = dimensions
    return parse_experiment(doc)


def test_settles_onto_a_standing_fixed_point(push):
    att = push.attractor
    z, roll, pitch, vx, vy, vz = att.states[0]
    assert att.kind == "fixed_point" and att.coordinates == ["base_z", "roll", "pitch", "base_vx", "base_vy", "base_vz"]
    assert 0.30 < z < 0.40 and abs(roll) < 0.02 and abs(pitch) < 0.04   # the torque PD sags: 1.2 deg nose down
    assert max(abs(vx), abs(vy), abs(vz)) < 1e-3
    assert 0 < att.found_at < push.experiment.attractor.settle_time
    assert push.warnings == []                # it is the expected standing state
    # a fixed point stays put: from the saved world, 1 s undisturbed keeps every tracked coordinate
    push.world.restore(push._state_id)
    for _ in range(round(1.0 / push.dt)):
        push.before_step(None, 0)              # the PD torques of every step
        push.world.step()
    assert np.abs(push.tracked_state() - att.states[0]).max() < 1e-4


def test_undisturbed_trial_recovers_after_one_window(push):
    result = push.run_trial(np.zeros(2))
    assert result.recovered and result.reason == ""
    assert result.sim_duration == pytest.approx(push.experiment.attractor.window, abs=2 * push.dt)


def test_huge_push_fails_early(push):
    result = push.run_trial(np.array([3000.0, 0.0]), record=True)
    assert not result.recovered and result.reason in FALLS
    assert result.sim_duration < 0.5 * push.t_max
    assert result.trajectory.t[-1] == pytest.approx(result.sim_duration)   # the fall is in the log
    assert math.isfinite(result.info["distance"]) and result.info["distance"] > 1.0


def _abduction_spread(**overrides):
    """laikago_push with one dimension: a torque on the two rear hip-abduction joints for
    0.5 s, on high-friction feet (they spread the rear feet, which then stick)."""
    rear = ["RR_hip_motor_2_chassis_joint", "RL_hip_motor_2_chassis_joint"]
    dims = [{"name": "abduction", "kind": "joint_torque", "lower": -80.0, "upper": 80.0, "unit": "N m"}]
    return experiment_with("laikago_push", dims, parameters=None, **{
        "system.settings.torque_joints": rear, "system.settings.torque_duration": 0.5,
        "system.settings.foot_friction": 1.2, **overrides})


def _toes(system):
    return np.array([system.world.client.getLinkState(system.robot.body, t)[0][:2] for t in system.toes])


def test_upright_at_rest_on_moved_feet_is_recovered_and_a_tipped_robot_fails():
    """Recovered = upright and at rest wherever the feet are: after the rear feet were spread
    (a new stance, held by friction against the PD torques), the robot stands still and level
    and has recovered, although its joints are not back at the settled pose (the old rule,
    'within eps of the settled joint state', calls it a timeout). Tipped over fails."""
    system = build_system(_abduction_spread())
    names = system.robot.joint_names
    joint_rule = build_system(_abduction_spread(**{"system.settings.recovery": "attractor",
                                                   "attractor.coordinates": names, "attractor.expected": None}))
    try:
        system.world.restore(system._state_id)
        q0, toes0 = system.robot.joint_state()[0], _toes(system)
        result = system.run_trial(np.array([30.0]))
        q, toes = system.robot.joint_state()[0], _toes(system)
        rear = [i for i, n in enumerate(names) if n.startswith("R") and "hip_motor_2_chassis" in n]
        # a different stance: the rear feet are > 1.5 cm farther apart, their joints deflected
        assert (np.ptp(toes[2:, 1]) - np.ptp(toes0[2:, 1])) > 0.015
        assert np.abs(q - q0)[rear].min() > 0.02
        assert result.recovered and result.reason == "" and 0.0 <= result.info["distance"] < 1.0
        # upright and at rest indeed: level and still (independent read-out of pybullet)
        (_, orn), (lin, ang) = (system.world.client.getBasePositionAndOrientation(system.robot.body),
                                system.world.client.getBaseVelocity(system.robot.body))
        roll, pitch, _ = system.world.client.getEulerFromQuaternion(orn)
        ref = system.attractor.states[0]
        assert abs(roll - ref[1]) < 0.1 and abs(pitch - ref[2]) < 0.1
        assert np.linalg.norm(lin) < 0.03 and np.linalg.norm(ang) < 0.2
        old = joint_rule.run_trial(np.array([30.0]))
        assert not old.recovered and old.reason == "timeout"
        tipped = system.run_trial(np.array([-80.0]))      # twice as hard the other way: it falls
        assert not tipped.recovered and tipped.reason in FALLS
        # it fell while the torque acted, before the distance counts: still a finite one (was inf)
        assert tipped.sim_duration < system.settings["torque_duration"]
        assert math.isfinite(tipped.info["distance"]) and tipped.info["distance"] > 1.0
    finally:
        system.close()
        joint_rule.close()


def test_pd_gains_are_si_a_joint_deflects_by_load_over_kp():
    """kp is N m/rad: with the trunk held in the air without gravity, a constant extra torque
    T on the knees deflects each by T / kp at rest (the static equilibrium kp (q* - q) + T = 0),
    for two gains. The legacy position-control gains are no torque per radian at all."""
    for kp in (300.0, 150.0):
        system = build_system(load_experiment("laikago_push", {"parameters": None, "system.settings.kp": kp}))
        try:
            c, body, ctrl = system.world.client, system.robot.body, system.controller
            pos, orn = c.getBasePositionAndOrientation(body)
            c.resetBasePositionAndOrientation(body, [pos[0], pos[1], pos[2] + 0.5], orn)
            c.createConstraint(body, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                               [pos[0], pos[1], pos[2] + 0.5], childFrameOrientation=orn)
            c.setGravity(0.0, 0.0, 0.0)
            load = 6.0
            ctrl.extra_torque = load * system._torque_mask
            for _ in range(1500):                          # 3 s: the kd-damped legs come to rest
                ctrl.before_step()
                system.world.step()
            q, qd, _ = system.robot.joint_state()
            knees = np.flatnonzero(system._torque_mask)
            assert np.abs(qd).max() < 1e-4
            assert q[knees] - ctrl.target[knees] == pytest.approx(np.full(len(knees), load / kp), rel=0.02)
            others = np.flatnonzero(system._torque_mask == 0)
            assert np.abs(q[others] - ctrl.target[others]).max() < 0.1 * load / kp
        finally:
            system.close()


def test_non_finite_or_huge_states_are_nan():
    from robustness_ros.core.systems.bullet.base_system import BulletSystem

    assert BulletSystem.non_finite([0.0, float("nan")], 1e3)
    assert BulletSystem.non_finite([0.0, float("-inf")], 1e3)
    assert BulletSystem.non_finite([0.0, 2e3], 1e3)
    assert not BulletSystem.non_finite([0.3, -0.2, 0.01], 1e3)


def test_upward_push_lifts_the_trunk():
    """push_z: 600 N up for 0.1 s on a 25.6 kg robot (weight 251 N) lifts it off the ground."""
    dims = [{"name": "lift", "kind": "push_z", "lower": 0.0, "upper": 600.0, "unit": "N"}]
    system = build_system(experiment_with("laikago_push", dims, parameters=None, **{"log.decimation": 1}))
    try:
        z0 = system.attractor.states[0, 0]
        tr = system.run_trial(np.array([600.0]), record=True).trajectory
        assert tr.base_pose[:, 2].max() > z0 + 0.01
        assert system.run_trial(np.array([100.0])).recovered
    finally:
        system.close()


def test_push_boundary_is_inside_the_bounds(push):
    assert push.run_trial(np.array([100.0, 0.0])).recovered
    assert push.run_trial(np.array([0.0, 100.0])).recovered
    assert not push.run_trial(np.array([300.0, 0.0])).recovered
    assert not push.run_trial(np.array([0.0, 300.0])).recovered


def test_restore_gives_bit_identical_trials(push):
    first = push.run_trial(np.array([150.0, 60.0]), record=True)
    push.run_trial(np.array([-250.0, 200.0]))          # something else in between
    second = push.run_trial(np.array([150.0, 60.0]), record=True)
    a, b = first.trajectory, second.trajectory
    assert len(a) > 10 and a.position.shape == (len(a), 12) and a.base_pose.shape == (len(a), 7)
    assert first.sim_duration == second.sim_duration and first.reason == second.reason
    assert np.array_equal(a.position, b.position) and np.array_equal(a.base_pose, b.base_pose)
    assert np.array_equal(a.velocity, b.velocity) and np.array_equal(a.effort, b.effort)
    # decimation: every log.decimation-th step after the first row, and the deciding step last
    assert np.allclose(np.diff(a.t[:-1]), push.experiment.log.decimation * push.dt)
    assert a.t[-1] == pytest.approx(first.sim_duration)


def test_push_momentum_matches_impulse_on_frictionless_ground():
    """With no friction the only horizontal force is the push: after it, the robot (legs
    held rigid) moves at F T / M."""
    system = build_system(load_experiment("laikago_push", {"parameters": None, "system.settings.foot_friction": 0.0}))
    try:
        system.world.client.changeDynamics(system.plane, -1, lateralFriction=0.0)
        result = system.run_trial(np.array([100.0, 0.0]), record=True)
        tr = result.trajectory
        late = (tr.t > 0.2) & (tr.t < 0.4)
        v = np.polyfit(tr.t[late], tr.base_pose[late, 0], 1)[0]
        expected = 100.0 * system.settings["push_duration"] / system.robot.total_mass
        assert v == pytest.approx(expected, rel=0.05)
        assert not result.recovered      # it slides away: not back at rest
    finally:
        system.close()


def test_parameter_change_resettles_and_changes_dynamics(push):
    default = push.experiment.parameters.defaults()
    z0 = push.attractor.states[0, 0]
    pushed = push.run_trial(np.array([150.0, 0.0]), record=True).trajectory
    push.set_parameters({**default, "knee_angle": -1.6})      # deeper crouch: lower base
    assert push.attractor.states[0, 0] < z0 - 0.03
    assert push.warnings == []                # still within the expected tolerance
    push.set_parameters({**default, "kp": 150.0})             # softer gains (N m/rad): another response
    softer = push.run_trial(np.array([150.0, 0.0]), record=True).trajectory
    n = min(len(pushed), len(softer))
    assert np.abs(softer.base_pose[:n, 2] - pushed.base_pose[:n, 2]).max() > 1e-4
    push.set_parameters(default)                              # back: same attractor again
    assert push.attractor.states[0, 0] == pytest.approx(z0, abs=1e-6)
    again = push.run_trial(np.array([150.0, 0.0]), record=True).trajectory
    assert np.allclose(again.base_pose, pushed.base_pose, atol=1e-9)
    with pytest.raises(ValueError, match="unknown parameter"):
        push.set_parameters({"not_a_parameter": 1.0})


def test_torque_mode_sags_more_with_lower_gain_and_more_mass():
    def settled_height(kp, mass):
        exp = load_experiment("laikago_push", {
            "parameters": None, "system.settings.kp": kp, "system.settings.base_mass": mass})
        system = build_system(exp)
        try:
            assert system.run_trial(np.zeros(2)).recovered
            return system.attractor.states[0, 0]
        finally:
            system.close()

    stiff = settled_height(300.0, 13.715)
    assert settled_height(150.0, 13.715) < stiff - 0.004
    assert settled_height(300.0, 20.0) < stiff - 0.001


def test_drop_starts_higher_and_tilted_and_a_big_drop_fails():
    system = build_system(load_experiment("laikago_drop", {"log.decimation": 1}))
    c = system.world.client
    try:
        z0, pitch0 = system.attractor.states[0, 0], system.attractor.states[0, 2]
        small = system.run_trial(np.array([0.05, 0.0]), record=True)
        assert small.recovered
        assert small.trajectory.base_pose[0, 2] == pytest.approx(z0 + 0.05, abs=1e-9)
        system.world.restore(system._state_id)
        low = system.robot.lowest_point()
        tilted = system.run_trial(np.array([0.1, 0.3]), record=True).trajectory
        _, pitch, _ = c.getEulerFromQuaternion(tilted.base_pose[0, 3:])
        assert pitch == pytest.approx(pitch0 + 0.3, abs=1e-6)       # positive: nose down
        system.world.restore(system._state_id)
        system.apply_disturbance(system_plan(system, [0.1, 0.3]))
        assert system.robot.lowest_point() == pytest.approx(low + 0.1, abs=1e-6)   # released 0.1 m above the ground
        big = system.run_trial(np.array([0.4, 0.5]))
        assert not big.recovered and big.reason in FALLS
        assert big.sim_duration < system.t_max
    finally:
        system.close()


def system_plan(system, values):
    from robustness_ros.core.systems.disturbances import Disturbance

    return Disturbance.from_vector(system.space, np.array(values, float), system.settings, system.dt)


def test_drop_outcome_is_not_a_function_of_impact_speed():
    """laikago_drop's two dimensions are two: at one drop height (one impact speed
    sqrt(2 g h)) the landing attitude decides, and at one pitch a higher, faster drop can
    recover where a lower one fails (so no impact-speed threshold separates the outcomes).
    The old D (height, downward velocity) had a single combined variable sqrt(v^2 + 2 g h)."""
    system = build_system(load_experiment("laikago_drop"))
    try:
        def ok(h, pitch):
            return system.run_trial(np.array([h, pitch])).recovered

        assert ok(0.1, 0.0) and not ok(0.1, 0.3)            # same impact speed, different outcome
        assert not ok(0.0, -0.3) and ok(0.2, -0.3)          # slower impact fails, faster recovers
    finally:
        system.close()


def test_ground_shake_fails_when_strong_and_gravity_comes_back():
    system = build_system(load_experiment("laikago_swing"))
    try:
        calm = system.run_trial(np.zeros(2))
        assert calm.recovered
        gentle = system.run_trial(np.array([0.02, 1.0]))
        assert gentle.recovered and gentle.sim_duration > system.settings["shake_duration"]
        strong = system.run_trial(np.array([0.1, 4.0]))
        assert not strong.recovered and strong.reason in FALLS
        # the shake is an inertial term on gravity: a restore must bring plain gravity back
        assert system.run_trial(np.zeros(2)).sim_duration == calm.sim_duration
    finally:
        system.close()


def test_joint_torque_disturbance():
    dims = [{"name": "knee_torque", "kind": "joint_torque", "lower": -40.0, "upper": 40.0, "unit": "N m"}]
    system = build_system(experiment_with("laikago_push", dims, parameters=None))
    try:
        small = system.run_trial(np.array([2.0]), record=True).trajectory
        base = system.run_trial(np.array([0.0]), record=True).trajectory
        n = min(len(small), len(base))
        assert np.abs(small.position[:n] - base.position[:n]).max() > 1e-5
        assert system.run_trial(np.array([2.0])).recovered
        assert not system.run_trial(np.array([-40.0])).recovered
    finally:
        system.close()


@pytest.mark.parametrize("overrides, field", [
    ({"system.settings.kp": -1.0}, "system.settings.kp"),
    ({"system.settings.kpp": 1.0}, "system.settings"),
    ({"system.settings.control_mode": "velocity"}, "system.settings.control_mode"),
    ({"system.settings.recovery": "joints"}, "system.settings.recovery"),
    ({"system.settings.upright_tilt_tolerance": 0.0}, "system.settings.upright_tilt_tolerance"),
    ({"system.settings.rest_speed": -1.0}, "system.settings.rest_speed"),
    ({"system.settings.torque_joints": ["elbow"]}, "system.settings.torque_joints"),
    ({"failure.max_roll": "far"}, "failure.max_roll"),
    ({"failure.max_height": 1.0}, "failure"),
    ({"attractor.coordinates": ["base_z", "knee"]}, "attractor.coordinates"),
    ({"attractor.type": "limit_cycle", "attractor.period": 0.5}, "attractor.type"),
])
def test_bad_settings_are_named(overrides, field):
    with pytest.raises(ExperimentError, match=field.replace(".", r"\.")):
        build_system(load_experiment("laikago_push", overrides))


def test_unsupported_kind_and_parameter_are_named():
    dims = [{"name": "push", "kind": "push_x", "lower": -1.0, "upper": 1.0},
            {"name": "angle", "kind": "initial_angle", "lower": -1.0, "upper": 1.0}]
    with pytest.raises(ExperimentError, match=r"disturbances\[1\]\.kind"):
        build_system(experiment_with("laikago_push", dims))
    with pytest.raises(ExperimentError, match=r"parameters\[0\]\.name"):  # refused by the check, before any world
        check_system(load_experiment("laikago_push", {"parameters.kp.name": "stiffness"}))


def test_same_seed_same_radius_serial_and_two_workers():
    from robustness_ros.core.evaluation import ProcessPool, SerialPool
    from robustness_ros.core.minrad.run import run_experiment_minrad

    exp = load_experiment("laikago_push")
    kwargs = {"samples": 4, "iterations": 4, "seed": 7}
    first = run_experiment_minrad(exp, SerialPool(), **kwargs)
    again = run_experiment_minrad(exp, SerialPool(), **kwargs)
    with ProcessPool(2) as pool:
        parallel = run_experiment_minrad(exp, pool, **kwargs)
    for other in (again, parallel):
        assert other.radius == first.radius and other.radius_upper == first.radius_upper
        assert [it.radius for it in other.history] == [it.radius for it in first.history]
    assert 0.0 < first.radius < 1.0          # the failure boundary lies inside D


def test_an_unexpected_attractor_is_reported():
    exp = load_experiment("laikago_push", {"attractor.expected": [0.1, 0.0, 1.2, 0.0, 0.0, 0.0]})
    system = build_system(exp)
    try:
        assert len(system.warnings) == 1 and "not the expected one" in system.warnings[0]
    finally:
        system.close()


def test_shaken_robot_slides_only_above_the_friction_limit():
    """Coulomb friction: on a ground accelerating at peak A (2 pi f)^2, a body with friction
    coefficient mu = 0.1 (toes 0.1 x plane 1.0) sticks below mu g = 0.98 m/s^2 and slides above.
    At pybullet's own 50 solver iterations: at 0.1 (below P's 0.4) the experiments' 20 leave the
    feet creeping too slowly to notice but too fast for the settled state's polish."""
    exp = load_experiment("laikago_swing", {"parameters": None, "system.settings.foot_friction": 0.1,
                                            "system.settings.solver_iterations": 50})
    system = build_system(exp)
    try:
        system.world.restore(system._state_id)
        settled = _toes(system)

        def slide(amplitude, frequency):
            """How far the feet moved along the shake axis (the compliant legs let the trunk
            sway without any slip, so the trunk's motion says less)."""
            system.run_trial(np.array([amplitude, frequency]))
            return np.abs(_toes(system) - settled)[:, 0].max()

        assert slide(0.02, 0.9) < 0.002       # peak 0.64 m/s^2
        assert slide(0.02, 1.5) > 0.01        # peak 1.78 m/s^2
    finally:
        system.close()
