"""The engine-neutral legged layer on the URDFs pybullet_data ships: the kinematic tree against
pybullet's own forward kinematics, the stance solver against that kinematics, the roles found
by the tree's depth, the Laikago's stance (toes under the hips; the old raked pose is a point
of it), the shake's fade-out, one clear error for each bad joint, link or pose, a URDF named
``package://`` in a scratch ament prefix, and ``robustness new-experiment``."""

import copy
import shutil
import subprocess
import sys

import numpy as np
import pybullet
import pytest

from robustness_ros.core.model.experiment import ExperimentError, load_experiment, parse_experiment
from robustness_ros.core.systems import build_system, check_system
from robustness_ros.core.systems.disturbances import Disturbance
from robustness_ros.core.systems.legged.kinematics import UrdfTree, solve_leg
from robustness_ros.core.systems.legged.layout import LeggedLayout
from robustness_ros.core.systems.settled import SettleError
from robustness_ros.core.systems.urdf import resolve_urdf

URDFS = ["laikago/laikago_toes_zup.urdf", "a1/a1.urdf", "aliengo/aliengo.urdf", "mini_cheetah/mini_cheetah.urdf",
         "quadruped/vision60.urdf"]


def tree_of(urdf):
    return UrdfTree.read(resolve_urdf(urdf))


def layout_of(urdf, **settings):
    tree = tree_of(urdf)
    return LeggedLayout.from_urdf(tree, tree.actuated, [n for n in tree.links if n != tree.root], settings)


@pytest.mark.parametrize("urdf", URDFS)
def test_kinematics_is_pybullets(urdf):
    """Every link frame at random joint angles, in the base frame, as pybullet computes it."""
    tree = tree_of(urdf)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(resolve_urdf(urdf), useFixedBase=True, physicsClientId=client)
        index = {pybullet.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
                 for j in range(pybullet.getNumJoints(body, physicsClientId=client))}
        q = dict(zip(tree.actuated, np.random.default_rng(1).uniform(-1.5, 1.5, len(tree.actuated)), strict=True))
        for name, angle in q.items():
            pybullet.resetJointState(body, index[name], angle, physicsClientId=client)
        pos, orn = pybullet.getBasePositionAndOrientation(body, physicsClientId=client)
        inertial = pybullet.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
        base = pybullet.multiplyTransforms(pos, orn, *pybullet.invertTransform(*inertial))
        to_base = pybullet.invertTransform(*base)
        assert len(index) == len(tree.joints)
        for joint, j in index.items():
            state = pybullet.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=client)
            expected = pybullet.multiplyTransforms(*to_base, state[4], state[5])[0]
            assert tree.position(tree.joints[joint].child, q) == pytest.approx(expected, abs=1e-6)
    finally:
        pybullet.disconnect(client)


@pytest.mark.parametrize("urdf", URDFS)
def test_roles_by_depth_and_the_stance_solver(urdf):
    """Four legs of abduction, hip, knee; the stance puts every foot where it was asked, by the
    kinematics (checked at the solution, not by the solver's own residual)."""
    lay = layout_of(urdf, hip_angle=0.8 if "cheetah" not in urdf else -0.8,
                    knee_angle={"laikago": -1.25, "a1": -1.6, "aliengo": -1.6}.get(urdf.split("/")[0], 1.6))
    assert len(lay.legs) == 4 and {lay.roles[leg.knee] for leg in lay.legs} == {"knee"}
    tree = lay.tree
    for offset, height in ((0.0, 0.27), (0.04, 0.25), (-0.03, 0.3)):
        for leg in lay.legs:
            guess = {leg.hip: 0.8 if "cheetah" not in urdf else -0.8, leg.knee: 1.6 if "cheetah" in urdf or
                     "vision" in urdf else -1.4}
            hip, knee = solve_leg(tree, leg.foot, leg.hip, leg.knee, guess, offset, height)
            q = {leg.hip: hip, leg.knee: knee}
            foot = tree.position(leg.foot, q) - tree.position(tree.joints[leg.hip].child, q)
            assert foot[0] == pytest.approx(offset, abs=1e-8) and -foot[2] == pytest.approx(height, abs=1e-8)


def test_abduction_spreads_every_foot_outward():
    """A1's abduction axes are all +x: the same joint angle moves left feet left and right
    feet left; abduction_angle > 0 spreads all four."""
    lay = layout_of("a1/a1.urdf", hip_angle=0.8, knee_angle=-1.6)
    tree = lay.tree
    values = {"abduction_angle": 0.1, "hip_angle": 0.8, "knee_angle": -1.6, "stance_height": None}
    spread, level = lay.angles(values), lay.angles({**values, "abduction_angle": 0.0})
    for leg in lay.legs:
        y, y0 = tree.position(leg.foot, spread)[1], tree.position(leg.foot, level)[1]
        assert abs(y) > abs(y0) + 0.01
    assert {lay.angles(values)[leg.abduction] for leg in lay.legs} == {0.1, -0.1}


def test_the_laikago_stands_with_its_toes_under_the_hips_and_the_raked_pose_is_a_toe_offset():
    """The shipped stance puts the toes under the hips; the first experiments' raked pose (hip
    0.67, knee -1.25) is the stance of the same height at toe_offset -0.122 m."""
    lay = layout_of("laikago/laikago_toes_zup.urdf", hip_angle=0.67, knee_angle=-1.25)
    exp = load_experiment("laikago_push_mujoco")
    values = {**exp.parameters.defaults(), "abduction_angle": 0.0, "hip_angle": 0.67, "knee_angle": -1.25}
    q = lay.angles(values)
    for leg in lay.legs:
        foot = lay.tree.position(leg.foot, q) - lay.tree.position(lay.tree.joints[leg.hip].child, q)
        assert abs(foot[0]) < 1e-6
    raked = lay.angles({**values, "toe_offset": -0.12224, "stance_height": 0.29618})
    assert [raked[leg.hip] for leg in lay.legs] == pytest.approx([0.67] * 4, abs=1e-3)
    assert [raked[leg.knee] for leg in lay.legs] == pytest.approx([-1.25] * 4, abs=1e-3)
    system = build_system(exp)
    try:   # settled: the toes are under the hips in the world too (the legs sag by mm)
        start = system.robot.set_state(system._start, system._scratch)
        for leg in lay.legs:
            hip, toe = start.xpos[system.robot.model.body(lay.tree.joints[leg.hip].child).id], \
                start.xpos[system.robot.model.body(leg.foot).id]
            assert abs(toe[0] - hip[0]) < 0.01
    finally:
        system.close()


def test_the_shake_fades_out_over_its_last_periods():
    from robustness_ros.core.model.spaces import Dimension, DisturbanceSpace

    space = DisturbanceSpace([Dimension("a", 0.0, 0.1, "m", "shake_amplitude"),
                              Dimension("f", 0.0, 4.0, "Hz", "shake_frequency")])
    dt = 0.002
    cut = Disturbance.from_vector(space, [0.05, 2.0], {"shake_duration": 2.0}, dt)
    faded = Disturbance.from_vector(space, [0.05, 2.0], {"shake_duration": 2.0, "shake_ramp_periods": 1.0}, dt)
    steps = np.arange(cut.shake_steps)
    w = 2 * np.pi * 2.0
    assert cut.ground_acceleration(steps, dt) == pytest.approx(-0.05 * w * w * np.sin(w * steps * dt))
    assert faded.shake_ramp_steps == 250 and faded.shake_steps == 1000       # one period of 0.5 s
    a = faded.ground_acceleration(steps, dt)
    assert a[:750] == pytest.approx(cut.ground_acceleration(steps[:750], dt))
    envelope = faded.shake_envelope(steps)
    assert np.all(np.diff(envelope) <= 1e-15) and envelope[-1] < 1e-4 and envelope[750] == 1.0
    assert abs(a[-1]) < 1e-3 and np.abs(np.diff(a)).max() < 0.2      # no jump at the end
    # the same fade-out on both engines' calls: a scalar step gives the array's value
    assert faded.ground_acceleration(900, dt) == pytest.approx(a[900])


def bad(urdf="a1/a1.urdf", **settings):
    doc = copy.deepcopy(load_experiment("a1_push_mujoco").raw)
    doc["system"]["settings"].update(settings)
    doc["parameters"] = []
    return build_system(parse_experiment(doc))


@pytest.mark.parametrize("settings, message", [
    ({"joints": {"abduction": ".*_hip_joint", "hip": ".*_upper_joint", "knee": ".*_knee_joint"}},
     r"system\.settings\.joints\.knee: '\.\*_knee_joint' matches none of \['FR_hip_joint'"),
    ({"joints": {"hip": ["FR_upper_joint", "FR_thigh"], "knee": ".*_lower_joint"}},
     r"system\.settings\.joints\.hip: unknown name\(s\) \['FR_thigh'\]; the URDF has"),
    ({"joints": {"elbow": ".*_lower_joint"}}, r"system\.settings\.joints\.elbow: unknown role 'elbow'"),
    ({"foot_links": ["FR_toe", "FR_foot"]}, r"system\.settings\.foot_links: unknown link\(s\) \['FR_foot'\]"),
    ({"torque_joints": ["FR_knee"]}, r"system\.settings\.torque_joints: unknown joint\(s\) \['FR_knee'\]"),
    ({"trunk_link": "base"}, r"system\.settings\.trunk_link: 'base' is not the root link .* \('trunk'\)"),
    ({"stance_height": 0.6}, r"system\.settings\.stance_height: the foot 'FR_toe' cannot reach 0\.6 m below"),
    ({"stance_height": None, "toe_offset": None, "knee_angle": 0.0},
     r"system\.settings\.knee_angle: joint 'FR_lower_joint' would stand at 0\.0000 rad, outside its URDF limits"),
])
def test_bad_joints_links_and_poses_get_one_clear_error(settings, message):
    with pytest.raises(ExperimentError, match=message):
        bad(**settings)


def test_a_pose_the_robot_cannot_stand_in_is_named():
    """Joints too soft to hold the trunk up (kp 5 N m/rad): it comes down while settling."""
    with pytest.raises(SettleError, match=r"the robot falls while settling \(.*\) .*stance_height, toe_offset"):
        bad(kp=5.0)


def test_a_stance_and_the_angles_it_would_ignore_are_refused():
    doc = load_experiment("a1_push_mujoco").raw
    doc["parameters"].append({"name": "knee_angle", "lower": -2.0, "upper": -1.0, "default": -1.6})
    with pytest.raises(ExperimentError, match=r"parameters: \['knee_angle'\] and stance_height both set"):
        check_system(parse_experiment(doc))
    doc = load_experiment("a1_push_mujoco").raw
    doc["system"]["settings"]["stance_height"] = None
    doc["parameters"] = [p for p in doc["parameters"] if p["name"] != "stance_height"]
    with pytest.raises(ExperimentError, match=r"parameters: toe_offset places the feet of a stance"):
        check_system(parse_experiment(doc))
    doc["parameters"] = []
    with pytest.raises(ExperimentError, match=r"system\.settings\.toe_offset: toe_offset places the feet"):
        check_system(parse_experiment(doc))
    with pytest.raises(ExperimentError, match=r"system\.settings\.urdf: system type 'legged' needs the robot's URDF"):
        check_system(load_experiment("a1_push_mujoco", {"system.settings.urdf": None}))


def scratch_package(prefix, name="my_robot"):
    """An installed ROS package in a scratch ament prefix: pybullet_data's A1 as
    share/my_robot/urdf/a1.urdf with its meshes named package://my_robot/meshes/..."""
    share = prefix / "share" / name
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / name).write_text("")
    source = resolve_urdf("a1/a1.urdf")
    shutil.copytree(f"{source.rsplit('/', 1)[0]}/meshes", share / "meshes")
    (share / "urdf").mkdir()
    text = open(source).read().replace('filename="meshes/', f'filename="package://{name}/meshes/')
    (share / "urdf" / "a1.urdf").write_text(text)
    return f"package://{name}/urdf/a1.urdf"


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_a_package_urdf_in_an_ament_prefix_loads(tmp_path, monkeypatch, engine):
    uri = scratch_package(tmp_path / "install")
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'elsewhere'}:{tmp_path / 'install'}")
    exp = load_experiment("a1_push", {"system.settings.urdf": uri, "system.settings.engine": engine,
                                      "parameters": None})
    system = build_system(exp)
    try:
        assert system.attractor.states[0][0] == pytest.approx(0.285, abs=0.01) and system.warnings == []
        assert system.run_trial(np.array([60.0, 0.0])).recovered
        description = system.robot_description()
        assert "package://" not in description and f"file://{tmp_path}/install/share/my_robot/meshes/" in description
    finally:
        system.close()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "elsewhere"))
    with pytest.raises(FileNotFoundError, match="package 'my_robot' is not in the ament index"):
        build_system(exp)


@pytest.mark.parametrize("urdf", ["a1/a1.urdf", "mini_cheetah/mini_cheetah.urdf", "quadruped/vision60.urdf"])
def test_new_experiment_writes_a_file_that_stands(tmp_path, urdf):
    """The template (joints by the tree, a stance, gains from the mass) settles and takes a
    small push; its joint names stay strings (Vision60's joints are named 0-11)."""
    out = tmp_path / "robot.yaml"
    done = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "new-experiment", "--urdf", urdf,
                           "--engine", "mujoco", "--output", str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    exp = load_experiment(out)
    assert exp.system.type == "legged" and exp.system.settings["urdf"] == urdf
    system = build_system(exp)
    try:
        assert system.warnings == [] and len(system.layout.legs) == 4
        weight = system.robot.total_mass * 9.81
        assert system.run_trial(np.array([0.2 * weight, 0.0])).recovered
        assert not system.run_trial(np.array([0.0, exp.space.dimensions[1].upper * 3])).recovered
    finally:
        system.close()
    bad_urdf = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "new-experiment", "--urdf", "nope.urdf"],
                              capture_output=True, text=True, timeout=60)
    assert bad_urdf.returncode == 2 and "--urdf: URDF 'nope.urdf'" in bad_urdf.stderr


def test_new_experiment_from_a_package_urdf_stands(tmp_path):
    """The README's steps: a URDF in the user's installed package, named package://, through
    the ament index, into a starting file that settles standing on MuJoCo."""
    import os

    uri = scratch_package(tmp_path / "install")
    env = {**os.environ, "AMENT_PREFIX_PATH": f"{tmp_path / 'install'}:{os.environ.get('AMENT_PREFIX_PATH', '')}"}
    out = tmp_path / "my_robot_push.yaml"
    done = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "new-experiment", "--urdf", uri, "--engine",
                           "mujoco", "--output", str(out)], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    assert f"urdf: {uri}" in out.read_text()
    done = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", str(out), "--workers", "1",
                           "--samples", "4", "--iterations", "3", "--log-mode", "off", "--json", "--quiet"],
                          capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    import json

    result = json.loads(done.stdout)
    assert result["attractor_warnings"] == [] and 0.0 < result["radius_upper"] < 1.0
