"""Laikago in a real MuJoCo world (``system.settings.engine: mujoco``): settling and the
attractor check, pushes that recover and tip, a momentum ground truth, drops and shakes, the
engine's state layout and servo torques read back from MuJoCo itself, batches equal to
one-by-one trials, determinism over worker processes, and the experiment files."""

import functools
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from robustness_ros.core.model.experiment import ExperimentError, load_experiment
from robustness_ros.core.systems import build_system

FALLS = {"pitch", "roll", "base_height", "non_foot_contact"}


@pytest.fixture(scope="module")
def push():
    system = build_system(load_experiment("laikago_push_mujoco"))
    yield system
    system.close()


def test_settles_standing_and_passes_the_attractor_check(push):
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.evaluation.factories import ExperimentSystemFactory
    from robustness_ros.core.minrad.attractor_check import check_experiment

    att = push.attractor
    z, roll, pitch, vx, vy, vz = att.states[0]
    assert type(push).__name__ == "MujocoLaikago"
    assert 0.30 < z < 0.40 and abs(roll) < 0.02 and abs(pitch) < 0.04
    assert max(abs(vx), abs(vy), abs(vz)) < 1e-3 and push.warnings == []
    assert 0 < att.found_at < push.experiment.attractor.settle_time
    # a fixed point stays put: 1 s of bare MuJoCo steps from the saved state
    m, d = push.robot.model, mujoco.MjData(push.robot.model)
    mujoco.mj_setState(m, d, push._start, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_step(m, d, nstep=round(1.0 / push.dt))
    assert np.abs(push.observe(push.robot.get_state(d))[0, push._coords] - att.states[0]).max() < 1e-4
    # the origin and a tiny sphere around it recover: an attractor, not a balanced saddle
    exp = push.experiment
    factory = ExperimentSystemFactory.from_experiment(exp)
    with SerialPool() as pool:
        check = check_experiment(exp, functools.partial(pool.evaluate, factory, parameters=exp.parameters.defaults()),
                                 exp.minrad.seed)
    assert check.stable and len(check.probes) == exp.attractor.stability_samples


def test_undisturbed_trial_recovers_after_one_window(push):
    result = push.run_trial(np.zeros(2))
    assert result.recovered and result.reason == ""
    assert result.sim_duration == pytest.approx(push.experiment.attractor.window, abs=2 * push.dt)


def test_small_push_recovers_and_large_pushes_tip(push):
    assert push.run_trial(np.array([100.0, 0.0])).recovered
    assert push.run_trial(np.array([0.0, 100.0])).recovered
    for big in ([300.0, 0.0], [0.0, 300.0], [3000.0, 0.0]):
        result = push.run_trial(np.array(big), record=True)
        assert not result.recovered and result.reason in FALLS
        assert result.sim_duration < 0.5 * push.t_max
        assert result.trajectory.t[-1] == pytest.approx(result.sim_duration)   # the fall is recorded
        assert math.isfinite(result.info["distance"]) and result.info["distance"] > 1.0


def test_push_momentum_matches_impulse_on_frictionless_ground():
    """No friction: the push is the only horizontal force, so after it the robot moves at F T / M."""
    system = build_system(load_experiment("laikago_push_mujoco", {"parameters": None,
                                                                  "system.settings.foot_friction": 0.0}))
    try:
        result = system.run_trial(np.array([100.0, 0.0]), record=True)
        tr = result.trajectory
        late = (tr.t > 0.2) & (tr.t < 0.4)
        v = np.polyfit(tr.t[late], tr.base_pose[late, 0], 1)[0]
        assert v == pytest.approx(100.0 * system.settings["push_duration"] / system.robot.total_mass, rel=0.01)
        assert system.robot.total_mass == pytest.approx(25.567, abs=1e-3)   # the URDF's links
        assert not result.recovered
    finally:
        system.close()


def test_batch_equals_one_by_one_and_restores_are_exact(push):
    rng = np.random.default_rng(3)
    pushes = rng.uniform(-300.0, 300.0, (6, 2))
    batch = push.run_batch(pushes, record=True)
    push.run_trial(np.array([-250.0, 200.0]))          # something else in between
    for d, b in zip(pushes, batch, strict=True):
        one = push.run_trial(d, record=True)
        assert (one.recovered, one.reason, one.sim_duration) == (b.recovered, b.reason, b.sim_duration)
        assert one.info == b.info
        for field in ("t", "position", "velocity", "effort", "base_pose", "link_transforms"):
            assert np.array_equal(getattr(one.trajectory, field), getattr(b.trajectory, field)), field
    assert len({r.recovered for r in batch}) == 2      # both outcomes in the batch
    a = batch[0].trajectory
    assert np.allclose(np.diff(a.t[:-1]), push.experiment.log.decimation * push.dt)


def test_state_layout_and_servo_torques_are_mujocos(push):
    """The offsets the compiled decision reads and the torques a log records, against MuJoCo's
    own MjData after a pushed second."""
    m, d = push.robot.model, mujoco.MjData(push.robot.model)
    mujoco.mj_setState(m, d, push._start, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    d.xfrc_applied[push.robot.body_ids[0], :2] = [80.0, -40.0]
    mujoco.mj_step(m, d, nstep=100)
    d.xfrc_applied[:] = 0.0
    mujoco.mj_forward(m, d)
    state, lay = push.robot.get_state(d), push.robot.layout
    assert state[lay.time] == d.time
    np.testing.assert_array_equal(state[lay.qpos:lay.qpos + 7], d.qpos[:7])
    np.testing.assert_array_equal(state[lay.joint_qvel], d.qvel[6:])
    obs = push.observe(state)[0]
    np.testing.assert_allclose(obs[9:12], d.xmat[1].reshape(3, 3) @ d.qvel[3:6], atol=1e-12)  # world frame
    np.testing.assert_allclose(push.robot.servo_torques(d.qpos[7:][None], d.qvel[6:][None])[0], d.actuator_force,
                               atol=1e-9)
    assert np.abs(d.actuator_force).max() <= push.settings["max_force"] + 1e-12


def test_drop_starts_higher_and_tilted_and_a_big_drop_fails():
    system = build_system(load_experiment("laikago_drop_mujoco", {"log.decimation": 1}))
    try:
        from robustness_ros.core.systems.disturbances import Disturbance

        z0, pitch0 = system.attractor.states[0, 0], system.attractor.states[0, 2]
        small = system.run_trial(np.array([0.05, 0.0]), record=True)
        assert small.recovered
        assert small.trajectory.base_pose[0, 2] == pytest.approx(z0 + 0.05, abs=1e-9)
        plan = Disturbance.from_vector(system.space, np.array([0.1, 0.3]), system.settings, system.dt)
        start = system.disturbed_start(plan)
        assert system.observe(start)[0, 4] == pytest.approx(pitch0 + 0.3, abs=1e-9)   # positive: nose down
        low = system.robot.lowest_point(system.robot.set_state(system._start, mujoco.MjData(system.robot.model)))
        lifted = system.robot.lowest_point(system.robot.set_state(start, mujoco.MjData(system.robot.model)))
        assert lifted == pytest.approx(low + 0.1, abs=1e-9)
        big = system.run_trial(np.array([0.4, 0.5]))
        assert not big.recovered and big.reason in FALLS
    finally:
        system.close()


def test_ground_shake_and_joint_torque_act():
    system = build_system(load_experiment("laikago_swing_mujoco"))
    try:
        calm = system.run_trial(np.zeros(2))
        gentle = system.run_trial(np.array([0.02, 1.0]))
        assert calm.recovered and gentle.recovered and gentle.sim_duration > system.settings["shake_duration"]
        strong = system.run_trial(np.array([0.1, 4.0]))
        assert not strong.recovered and strong.reason in FALLS
    finally:
        system.close()
    dims = [{"name": "knee_torque", "kind": "joint_torque", "lower": -40.0, "upper": 40.0, "unit": "N m"}]
    doc = load_experiment("laikago_push_mujoco").raw
    doc.update(disturbances=dims, parameters=None)
    from robustness_ros.core.model.experiment import parse_experiment

    system = build_system(parse_experiment(doc))
    try:
        small = system.run_trial(np.array([2.0]), record=True).trajectory
        rest = system.run_trial(np.array([0.0]), record=True).trajectory
        n = min(len(small), len(rest))
        assert np.abs(small.position[:n] - rest.position[:n]).max() > 1e-5
        assert small.effort[0] == pytest.approx(rest.effort[0] + 2.0 * system.layout.torque_mask)
        assert not system.run_trial(np.array([-40.0])).recovered
    finally:
        system.close()


def test_same_seed_same_radius_serial_and_two_workers():
    from robustness_ros.core.evaluation import ProcessPool, SerialPool
    from robustness_ros.core.minrad.run import run_experiment_minrad

    exp = load_experiment("laikago_push_mujoco")
    kwargs = {"samples": 8, "iterations": 4, "seed": 7}
    first = run_experiment_minrad(exp, SerialPool(), **kwargs)
    with ProcessPool(2) as pool:
        parallel = run_experiment_minrad(exp, pool, **kwargs)
    assert parallel.radius == first.radius and parallel.radius_upper == first.radius_upper
    assert [it.radius for it in parallel.history] == [it.radius for it in first.history]
    assert 0.0 < first.radius < 1.0


@pytest.mark.parametrize("name", ["laikago_push", "laikago_drop", "laikago_swing"])
def test_mujoco_experiment_is_its_pybullet_twin_with_the_engine_set(name):
    """The sibling files differ from the pybullet experiments only in name, description and engine."""
    base, twin = load_experiment(name).raw, load_experiment(f"{name}_mujoco").raw
    assert twin["system"]["settings"].pop("engine") == "mujoco"
    for doc in (base, twin):
        doc.pop("name")
        doc.pop("description")
    assert twin == base


@pytest.mark.parametrize("overrides, field", [
    ({"system.settings.engine": "ode"}, "system.settings.engine"),
    ({"system.settings.control_mode": "position"}, "system.settings.control_mode"),
    ({"system.settings.mujoco_integrator": "verlet"}, "system.settings.mujoco_integrator"),
    ({"system.settings.foot_links": ["hoof"]}, "system.settings.foot_links"),
    ({"attractor.coordinates": ["base_z", "knee"]}, "attractor.coordinates"),
])
def test_bad_settings_are_named(overrides, field):
    with pytest.raises(ExperimentError, match=field.replace(".", r"\.")):
        build_system(load_experiment("laikago_push_mujoco", overrides))


def test_log_carries_tf_and_robot_description_read_by_rosbags(tmp_path):
    """A minRad run on the MuJoCo engine logs the URDF (/robot_description, its meshes resolved)
    and every recorded step's link frames (/tf, world -> chassis -> every link), read back with
    rosbags; composed, the first frame is the settled robot standing on its toes."""
    import xml.etree.ElementTree as ET

    from rosbags.highlevel import AnyReader

    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun
    from robustness_ros.core.model.frames import parent_indices, world_frames

    with SerialPool() as pool:
        result = MinRadRun.from_request("laikago_push_mujoco", samples=2, iterations=1, seed=0,
                                        log_directory=str(tmp_path)).execute(pool)
    with AnyReader([Path(result.log_path)]) as reader:
        msgs = [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()]
    urdf = ET.fromstring(next(m.data for topic, m in msgs if topic == "/robot_description"))
    links = {link.get("name") for link in urdf.iter("link")}
    tfs = [m for topic, m in msgs if topic == "/tf"]
    assert tfs
    first = tfs[0].transforms
    assert first[0].header.frame_id == "world" and first[0].child_frame_id == "chassis"
    assert {x.child_frame_id for x in first} == links
    names = [x.child_frame_id for x in first]
    rel = np.array([[[x.transform.translation.x, x.transform.translation.y, x.transform.translation.z,
                      x.transform.rotation.x, x.transform.rotation.y, x.transform.rotation.z, x.transform.rotation.w]
                     for x in first]])
    world = world_frames(rel, parent_indices(names, [x.header.frame_id for x in first]))[0]
    toes = [i for i, n in enumerate(names) if n.startswith("toe")]
    assert 0.3 < world[0, 2] < 0.4 and np.all(np.abs(world[toes, 2] - 0.03) < 0.01)   # toe spheres, r = 3 cm


def test_shared_attitude_math_is_pybullets():
    """The legged layer's roll, pitch, yaw (both engines' predicates read them) against
    pybullet's own conversions, over random attitudes."""
    import pybullet

    from robustness_ros.core.systems.legged.observe import euler_from_quaternion, quaternion_from_euler

    rng = np.random.default_rng(0)
    for q in rng.normal(size=(200, 4)):
        q /= np.linalg.norm(q)
        np.testing.assert_allclose(euler_from_quaternion(*q), pybullet.getEulerFromQuaternion(q), atol=1e-9)
    for rpy in rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], size=(200, 3)):
        np.testing.assert_allclose(quaternion_from_euler(*rpy), pybullet.getQuaternionFromEuler(rpy), atol=1e-12)


def test_a_diverging_trial_is_nan_and_writes_no_mujoco_log(push, tmp_path, monkeypatch):
    """MuJoCo resets a diverged simulation to its initial state; the trial says ``nan`` (not
    a fall of the reset robot) and MuJoCo's warning goes to the logger, not to a file."""
    from robustness_ros.core.dynamics.recovery import NAN
    from robustness_ros.core.systems.mujoco.batch import run_trials

    monkeypatch.chdir(tmp_path)
    lay = push.robot.layout
    for column in (lay.joint_qvel[0], lay.qvel + 3):
        start = push._start.copy()
        start[column] = 1e12
        out = run_trials(push.engine, push._rule, start[None], lambda active, first, nstep: None, np.zeros(1))[0]
        assert out.code == NAN and out.steps <= 1
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
