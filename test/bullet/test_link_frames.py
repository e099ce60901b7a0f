"""The link frames a pybullet trajectory records (the TF tree a log's /tf holds) against the
URDF's own kinematics, and the robot_description a viewer gets."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest

from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.model.frames import compose, inverse, quat_multiply, world_frames
from robustness_ros.core.systems import build_system
from robustness_ros.core.systems.registry import robot_description


def axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.array([*(axis * np.sin(angle / 2)), np.cos(angle / 2)])


def rpy_quaternion(r, p, y):
    """URDF's fixed-axis roll, pitch, yaw: R = Rz(y) Ry(p) Rx(r)."""
    return quat_multiply(axis_angle([0, 0, 1], y), quat_multiply(axis_angle([0, 1, 0], p), axis_angle([1, 0, 0], r)))


def urdf_joint_transform(joint: ET.Element, q: float) -> np.ndarray:
    """parent -> child of a URDF joint at position ``q``: origin, then the rotation about the axis."""
    origin = joint.find("origin")
    xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
    rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
    axis = joint.find("axis")
    axis = [float(v) for v in axis.get("xyz").split()] if axis is not None else [1.0, 0.0, 0.0]
    moving = np.array([0.0, 0.0, 0.0, *axis_angle(axis, q if joint.get("type") != "fixed" else 0.0)])
    return compose(np.array([*xyz, *rpy_quaternion(*rpy)]), moving)


def same_pose(a, b, atol=1e-6):
    d = compose(inverse(a), b)
    return np.allclose(d[:3], 0, atol=atol) and abs(abs(d[6]) - 1.0) < atol


@pytest.mark.parametrize("name, disturbance", [("bullet_pendulum", [1.0, 0.5]), ("laikago_push", [250.0, -80.0]),
                                             ("laikago_push_mujoco", [250.0, -80.0])])
def test_link_transforms_follow_the_urdf_joints(name, disturbance):
    exp = load_experiment(name)
    system = build_system(exp)
    traj = system.run_trial(np.array(disturbance), record=True).trajectory
    assert traj.links[0] == traj.link_parents[0] or traj.link_parents[0] == "world"
    assert traj.link_transforms.shape == (len(traj), len(traj.links), 7)
    urdf = ET.fromstring(system.robot_description())
    joints = {j.find("child").get("link"): j for j in urdf.iter("joint")}
    assert set(joints) == set(traj.links[1:])  # one joint per link but the base
    for k in (0, len(traj) // 2, len(traj) - 1):
        q = dict(zip(traj.names, traj.position[k], strict=True))
        for i, link in enumerate(traj.links[1:], start=1):
            joint = joints[link]
            assert traj.link_parents[i] == joint.find("parent").get("link")
            expected = urdf_joint_transform(joint, q.get(joint.get("name"), 0.0))
            assert same_pose(traj.link_transforms[k, i], expected), (name, k, link)
    if traj.base_pose is not None:  # the base link's frame is the logged base pose (inertial origin 0 here)
        parents = [traj.links.index(p) if p in traj.links else -1 for p in traj.link_parents]
        world = world_frames(traj.link_transforms, parents)
        np.testing.assert_allclose(world[:, 0], traj.base_pose, atol=1e-9)
        assert world[-1, 1:, 2].min() > -0.05  # no link through the ground


def test_robot_description_resolves_meshes_and_follows_the_design():
    laikago = load_experiment("laikago_push")
    text = robot_description(laikago, laikago.parameters.defaults())
    meshes = [m.get("filename") for m in ET.fromstring(text).iter("mesh")]
    assert meshes and all(m.startswith("file:///") and Path(urlparse(m).path).is_file() for m in meshes)
    pendulum = load_experiment("bullet_pendulum")
    short = ET.fromstring(robot_description(pendulum, {"length": 0.5, "damping": 1.0}))
    bob = short.find("./link[@name='bob']/inertial/origin").get("xyz").split()
    assert float(bob[2]) == -0.5
    assert robot_description(load_experiment("pendulum"), {}) is None  # an ODE system draws no robot


def test_the_base_link_frame_is_not_its_centre_of_mass(tmp_path):
    """A base whose inertial origin is offset: its URDF frame (what /tf and a viewer use) is
    the centre of mass pose moved back by that offset, so a fixed child sits at its joint
    origin in it."""
    from robustness_ros.core.systems.bullet.frames import LinkFrames
    from robustness_ros.core.systems.bullet.world import BulletWorld

    urdf = tmp_path / "offset.urdf"
    urdf.write_text("""<?xml version="1.0"?>
<robot name="offset">
  <link name="base"><inertial><origin xyz="0.3 0.1 -0.2" rpy="0.4 0 0.2"/><mass value="2"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="tip"><inertial><origin xyz="0 0 0"/><mass value="0.1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="fix" type="fixed"><parent link="base"/><child link="tip"/><origin xyz="0.5 0 0"/></joint>
</robot>""")
    world = BulletWorld(1 / 240)
    body = world.load(str(urdf), (1.0, 2.0, 3.0), (0.0, 0.0, np.sin(0.3), np.cos(0.3)))
    frames = LinkFrames(world.client, body)
    poses = np.array(frames.world_poses())
    assert frames.links == ["base", "tip"] and frames.parent_names == ["world", "base"]
    np.testing.assert_allclose(poses[0, :3], [1.0, 2.0, 3.0], atol=1e-9)  # loadURDF places the URDF frame
    assert same_pose(compose(inverse(poses[0]), poses[1]), np.array([0.5, 0, 0, 0, 0, 0, 1.0]))
    world.close()
