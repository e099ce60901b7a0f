"""Embedded schemas and the fast CDR encoders against independent implementations."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from robustness_ros.core.logs import schemas as ros2_schemas
from robustness_ros.core.logs.cdr import (
    decode_joint_state,
    decode_pose_stamped,
    decode_tf,
    encode_joint_states,
    encode_poses,
    encode_tf,
)
from robustness_ros.core.logs.topics import TOPICS

ROOT = Path(__file__).resolve().parents[2]


def installed_share() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    return [Path(p) / "share" for p in prefixes]


@pytest.mark.parametrize("type_name", sorted(ros2_schemas.STANDARD_DEFINITIONS))
def test_standard_definitions_are_verbatim_jazzy(type_name):
    pkg, name = type_name.split("/")
    files = [s / pkg / "msg" / f"{name}.msg" for s in installed_share() if (s / pkg / "msg" / f"{name}.msg").is_file()]
    if not files:
        pytest.skip(f"{type_name}.msg is not installed here")
    assert ros2_schemas.STANDARD_DEFINITIONS[type_name] == files[0].read_text()


def test_project_definitions_come_from_the_source_tree():
    for type_name in TOPICS.values():
        pkg, name = type_name.split("/")
        if pkg == "robustness_interfaces":
            assert ros2_schemas.definition(type_name) == (ROOT / "robustness_interfaces" / "msg" / f"{name}.msg").read_text()


@pytest.mark.parametrize("type_name", sorted(set(TOPICS.values())))
def test_every_schema_parses_in_rosbags_and_mcap_ros2(type_name):
    text = ros2_schemas.schema_text(type_name)
    name = ros2_schemas.schema_name(type_name)
    types = get_types_from_msg(text, name)
    assert name in types
    deps = ros2_schemas.dependencies(type_name)
    assert all(f"MSG: {d}\n" in text for d in deps)
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    assert name in store.fielddefs
    assert name in generate_dynamic(name, text)
    # each dependency section appears exactly once
    sections = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert len(sections) == len(set(sections))


def test_unknown_type_is_a_clear_error():
    with pytest.raises(ros2_schemas.SchemaError, match="no message definition known"):
        ros2_schemas.schema_text("nav_msgs/Odometry")
    with pytest.raises(ros2_schemas.SchemaError, match="not found"):
        ros2_schemas.definition("robustness_interfaces/NoSuchMessage")


def reference(type_name):
    name = ros2_schemas.schema_name(type_name)
    return serialize_dynamic(name, ros2_schemas.schema_text(type_name))[name]


@pytest.mark.parametrize("names,effort", [
    (["a", "hip_joint", "knee_joint_long_name_x"], True),
    (["a", "b"], False),
    ([], False),
    (["only"], True),
])
@pytest.mark.parametrize("frame", ["trial_0", "trial_12345", "t"])
def test_joint_state_bytes_equal_the_generic_encoder(names, effort, frame):
    rng = np.random.default_rng(len(names) + len(frame))
    steps = 5
    times = np.array([1_700_000_000_123_456_789 + 4_166_667 * k for k in range(steps)], dtype=np.int64)
    pos, vel, eff = (rng.normal(size=(steps, len(names))) for _ in range(3))
    pos[0, :1] = np.nan  # NaN states (diverged trials) survive
    fast = encode_joint_states(times, frame, names, pos, vel, eff if effort else None)
    ref = reference("sensor_msgs/JointState")
    for k in range(steps):
        msg = {"header": {"stamp": {"sec": int(times[k] // 10**9), "nanosec": int(times[k] % 10**9)}, "frame_id": frame},
               "name": names, "position": pos[k].tolist(), "velocity": vel[k].tolist(),
               "effort": eff[k].tolist() if effort else []}
        assert fast[k] == ref(msg)
        stamp, frame_id, got_names, p, v, e = decode_joint_state(fast[k])
        assert stamp == times[k] and frame_id == frame and got_names == names
        np.testing.assert_array_equal(p, pos[k])
        np.testing.assert_array_equal(v, vel[k])
        assert len(e) == (len(names) if effort else 0)


@pytest.mark.parametrize("frame", ["trial_0", "trial_7777", "ab"])
def test_pose_bytes_equal_the_generic_encoder(frame):
    times = np.array([5, 10**9 + 7, 2 * 10**9], dtype=np.int64)
    poses = np.arange(21, dtype=float).reshape(3, 7) / 7
    fast = encode_poses(times, frame, poses)
    ref = reference("geometry_msgs/PoseStamped")
    for k in range(3):
        x, y, z, qx, qy, qz, qw = poses[k].tolist()
        msg = {"header": {"stamp": {"sec": int(times[k] // 10**9), "nanosec": int(times[k] % 10**9)}, "frame_id": frame},
               "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}
        assert fast[k] == ref(msg)
        stamp, frame_id, pose = decode_pose_stamped(fast[k])
        assert stamp == times[k] and frame_id == frame
        np.testing.assert_array_equal(pose, poses[k])


@pytest.mark.parametrize("frames", [[("world", "chassis")], [("world", "chassis"), ("chassis", "FR_hip_motor"),
                                                              ("FR_hip_motor", "toe")], []])
def test_tf_bytes_equal_the_generic_encoder(frames):
    parents, children = [p for p, _ in frames], [c for _, c in frames]
    rng = np.random.default_rng(len(frames))
    times = np.array([5, 10**9 + 7, 2 * 10**9 + 3], dtype=np.int64)
    transforms = rng.normal(size=(3, len(frames), 7))
    fast = encode_tf(times, parents, children, transforms)
    ref = reference("tf2_msgs/TFMessage")
    for k in range(3):
        stamp = {"sec": int(times[k] // 10**9), "nanosec": int(times[k] % 10**9)}
        msg = {"transforms": [
            {"header": {"stamp": stamp, "frame_id": p}, "child_frame_id": c,
             "transform": {"translation": dict(zip("xyz", transforms[k, i, :3].tolist(), strict=True)),
                           "rotation": dict(zip("xyzw", transforms[k, i, 3:].tolist(), strict=True))}}
            for i, (p, c) in enumerate(frames)]}
        assert fast[k] == ref(msg)
        stamp_ns, got_parents, got_children, got = decode_tf(fast[k])
        assert got_parents == parents and got_children == children
        np.testing.assert_array_equal(got, transforms[k])
        assert stamp_ns == (times[k] if frames else 0)
