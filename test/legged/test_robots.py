"""The shipped robots beyond the Laikago (Unitree A1 and Aliengo, MIT Mini Cheetah, Ghost
Vision60), each configured by its experiment file alone: it settles standing and passes the
attractor check, a small push recovers and a large one tips, the frictionless momentum ground
truth, the same file on both engines, and the MuJoCo twins. On MuJoCo where the engine does not
matter (the speed); the A1 on pybullet too."""

import math

import numpy as np
import pytest

from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

ROBOTS = ["a1_push", "aliengo_push", "mini_cheetah_push", "vision60_push"]
TWINS = [*ROBOTS, "a1_drop", "a1_swing"]
FALLS = {"pitch", "roll", "base_height", "non_foot_contact"}


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    system = build_system(load_experiment(f"{request.param}_mujoco"))
    yield system
    system.close()


def passes_attractor_check(system) -> bool:
    """The run's own attractor check (the origin, then contraction probes) at the defaults."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    exp = system.experiment
    with SerialPool() as pool:
        check = MinRadRun.from_request(exp, log_mode="off").attractor_check(pool)
    return check.stable and not check.problem() and len(check.probes) == exp.attractor.stability_samples


def test_settles_standing_and_passes_the_attractor_check(robot):
    att = robot.attractor
    z, roll, pitch, vx, vy, vz = att.states[0]
    assert robot.warnings == [] and 0 < att.found_at < robot.experiment.attractor.settle_time
    assert z == pytest.approx(robot.experiment.attractor.expected[0], abs=0.01)   # standing on its feet
    assert abs(roll) < 0.01 and abs(pitch) < 0.01 and max(abs(vx), abs(vy), abs(vz)) < 1e-3
    assert passes_attractor_check(robot)


def test_small_push_recovers_and_large_push_tips(robot):
    bound = robot.space.dimensions[0].upper
    for small in ([0.25 * bound, 0.0], [0.0, -0.25 * bound]):
        assert robot.run_trial(np.array(small)).recovered
    big = robot.run_trial(np.array([0.0, bound]), record=True)    # sideways, twice the weight for 0.1 s
    assert not big.recovered and big.reason in FALLS and big.sim_duration < 0.5 * robot.t_max
    assert math.isfinite(big.info["distance"]) and big.info["distance"] > 1.0


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_push_momentum_matches_impulse_on_frictionless_ground(engine):
    """No friction: the push is the only horizontal force, so after it the A1 moves at F T / M
    (M: the URDF's links, 12.458 kg)."""
    system = build_system(load_experiment("a1_push", {"parameters": None, "system.settings.engine": engine,
                                                      "system.settings.foot_friction": 0.0}))
    try:
        if engine == "pybullet":
            system.world.client.changeDynamics(system.plane, -1, lateralFriction=0.0)
        result = system.run_trial(np.array([50.0, 0.0]), record=True)
        tr = result.trajectory
        late = (tr.t > 0.2) & (tr.t < 0.4)
        v = np.polyfit(tr.t[late], tr.base_pose[late, 0], 1)[0]
        assert system.robot.total_mass == pytest.approx(12.458, abs=1e-3)
        assert v == pytest.approx(50.0 * system.settings["push_duration"] / 12.458, rel=0.03)
        assert not result.recovered
    finally:
        system.close()


def test_the_same_file_runs_on_pybullet():
    """a1_push is a pybullet experiment: it settles where MuJoCo's twin does (within 1 cm, level),
    passes the attractor check and decides a small and a large push alike."""
    system = build_system(load_experiment("a1_push"))
    twin = build_system(load_experiment("a1_push_mujoco", {"parameters": None}))
    try:
        assert type(system).__name__ == "BulletLegged" and system.warnings == []
        assert system.attractor.states[0][:3] == pytest.approx(twin.attractor.states[0][:3], abs=0.01)
        assert passes_attractor_check(system)
        for push, recovers in (([60.0, 0.0], True), ([0.0, 240.0], False)):
            assert system.run_trial(np.array(push)).recovered == twin.run_trial(np.array(push)).recovered == recovers
    finally:
        system.close()
        twin.close()


def test_a1_swing_on_pybullet_creeps_and_passes_the_attractor_check():
    """Settled on pybullet the A1 creeps (its pitch at about -4e-6 rad/s, undisturbed or not):
    its probes rise with it, so the check probes the undisturbed run too, finds a creep (the
    same rise in each quarter) and a flat excess over it, and accepts (docs/core.md)."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    with SerialPool() as pool:
        check = MinRadRun.from_request(load_experiment("a1_swing"), log_mode="off").attractor_check(pool)
    assert check.stable and check.method == "contraction", check.problem()
    drift = check.drift.info["peaks"]
    rises = np.diff(drift)
    assert np.all(rises > 0) and rises.max() < 1.1 * rises.min(), drift       # linear: a creep
    for probe in check.probes:
        peaks = probe.info["peaks"]
        assert peaks[3] > 1.1 * peaks[1]                                       # alone it reads as growth
        assert probe.info["growth"] < 1.1 and probe.recovered                  # beyond the creep it does not grow


def test_a1_drops_and_shakes():
    drop = build_system(load_experiment("a1_drop_mujoco"))
    swing = build_system(load_experiment("a1_swing_mujoco"))
    try:
        assert drop.warnings == [] and swing.warnings == []
        assert drop.run_trial(np.array([0.05, 0.1])).recovered
        assert not drop.run_trial(np.array([0.3, -0.5])).recovered       # high, landing nose up
        assert swing.run_trial(np.array([0.01, 1.0])).recovered
        assert not swing.run_trial(np.array([0.1, 4.0])).recovered
    finally:
        drop.close()
        swing.close()


@pytest.mark.parametrize("name", TWINS)
def test_mujoco_experiment_is_its_pybullet_twin_with_the_engine_set(name):
    base, twin = load_experiment(name).raw, load_experiment(f"{name}_mujoco").raw
    assert twin["system"]["settings"].pop("engine") == "mujoco"
    for doc in (base, twin):
        doc.pop("name")
        doc.pop("description")
    assert twin == base
