"""A synthetic run written to MCAP and read back: with rosbags (an independent reader), with
the mcap library (profile, QoS metadata, compression) and with our own reader."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2.metadata import parse_qos

from robustness_ros import __version__
from robustness_ros.core.logs.reader import open_log

from .synth import DIMS, JOINTS, URDF, kept_steps, make_trials, trajectory, write_run

DECIMATION = 3


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("rt") / "run.mcap"
    trials = make_trials(12, steps=50)
    # trial 11 is long and gets capped by max_steps
    trials[11].result.trajectory = trajectory(400, 11)
    write_run(path, trials, mode="all", decimation=DECIMATION, max_steps=100)
    return path, trials


def read_all(path: Path):
    with AnyReader([path]) as reader:
        out = [(c.topic, ts, reader.deserialize(raw, c.msgtype)) for c, ts, raw in reader.messages()]
        types = {c.topic: c.msgtype for c in reader.connections}
    return out, types


def test_rosbags_reads_every_trial_and_value(run):
    path, trials = run
    msgs, types = read_all(path)
    assert types == {
        "/run_info": "robustness_interfaces/msg/RunInfo", "/disturbance": "robustness_interfaces/msg/Disturbance",
        "/robot_description": "std_msgs/msg/String", "/tf": "tf2_msgs/msg/TFMessage",
        "/joint_states": "sensor_msgs/msg/JointState", "/base_pose": "geometry_msgs/msg/PoseStamped",
        "/trial": "robustness_interfaces/msg/TrialOutcome", "/iteration": "robustness_interfaces/msg/IterationRecord",
        "/summary": "robustness_interfaces/msg/MinRadSummary",
    }
    outcomes = [m for topic, _, m in msgs if topic == "/trial"]
    assert [m.trial_id for m in outcomes] == [t.trial_id for t in trials]
    for m, tr in zip(outcomes, trials, strict=True):
        assert m.iteration == tr.iteration and m.radius == tr.radius
        assert list(m.names) == DIMS
        np.testing.assert_array_equal(m.normalized, tr.normalized)
        np.testing.assert_array_equal(m.physical, tr.disturbance)
        assert m.recovered == tr.result.recovered and m.reason == tr.result.reason
        assert m.sim_duration == tr.result.sim_duration and m.wall_duration == tr.result.wall_duration
        assert m.header.frame_id == f"trial_{tr.trial_id}"

    for tr in trials:
        frame = f"trial_{tr.trial_id}"
        traj = tr.result.trajectory
        keep = kept_steps(len(traj), DECIMATION, 100)
        js = [m for topic, _, m in msgs if topic == "/joint_states" and m.header.frame_id == frame]
        assert len(js) == len(keep), frame
        for m, k in zip(js, keep, strict=True):
            assert list(m.name) == JOINTS
            np.testing.assert_array_equal(m.position, traj.position[k])
            np.testing.assert_array_equal(m.velocity, traj.velocity[k])
            if traj.effort is None:
                assert len(m.effort) == 0
            else:
                np.testing.assert_array_equal(m.effort, traj.effort[k])
        stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in js}  # this trial's steps
        poses = [m for topic, _, m in msgs if topic == "/base_pose" and stamp_ns(m.header) in stamps]
        tfs = [m for topic, _, m in msgs if topic == "/tf" and stamp_ns(m.transforms[0].header) in stamps]
        if traj.base_pose is None:
            assert poses == [] and tfs == []
        else:
            assert len(poses) == len(keep) and {p.header.frame_id for p in poses} == {"world"}
            got = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z, p.pose.orientation.x,
                             p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w] for p in poses])
            np.testing.assert_array_equal(got, traj.base_pose[keep])
            assert len(tfs) == len(keep)
            for m, k in zip(tfs, keep, strict=True):
                assert [(x.header.frame_id, x.child_frame_id) for x in m.transforms] == [("world", "base"),
                                                                                          ("base", "leg")]
                got = np.array([[x.transform.translation.x, x.transform.translation.y, x.transform.translation.z,
                                 x.transform.rotation.x, x.transform.rotation.y, x.transform.rotation.z,
                                 x.transform.rotation.w] for x in m.transforms])
                np.testing.assert_array_equal(got, traj.link_transforms[k])
        # stamps step with the simulated time; the disturbance marks t = 0
        dist = [m for topic, _, m in msgs if topic == "/disturbance" and m.header.frame_id == frame]
        assert len(dist) == 1 and list(dist[0].names) == DIMS
        np.testing.assert_array_equal(dist[0].values, tr.disturbance)
        t0 = dist[0].header.stamp.sec * 10**9 + dist[0].header.stamp.nanosec
        rel = np.array([(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec - t0) / 1e9 for m in js])
        np.testing.assert_allclose(rel, traj.t[keep], atol=1e-9, rtol=0)

    iterations = [m for topic, _, m in msgs if topic == "/iteration"]
    assert [(m.iteration, m.radius, m.failures, m.all_recovered) for m in iterations] == [(0, 1.0, 0, True),
                                                                                          (1, 0.5, 1, False)]
    (description,) = [m for topic, _, m in msgs if topic == "/robot_description"]
    assert description.data == URDF
    (info,) = [m for topic, _, m in msgs if topic == "/run_info"]
    assert info.experiment == "synthetic_push" and info.seed == 7 and info.package_version == __version__
    assert list(info.parameter_names) == ["kp", "damping"] and list(info.parameter_values) == [40.0, 0.25]
    assert info.command.startswith("robustness minrad")


def stamp_ns(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def test_timeline_is_monotonic_and_sequential(run):
    path, _ = run
    msgs, _ = read_all(path)
    times = [ts for _, ts, _ in msgs]
    assert times == sorted(times)
    js = [(m.header.frame_id, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) for t, _, m in msgs
          if t == "/joint_states"]
    stamps = [s for _, s in js]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))  # strictly increasing across trials
    frames = [f for f, _ in js]
    assert frames == sorted(frames, key=lambda f: int(f.split("_")[1]))  # one trial after the other
    assert msgs[0][0] == "/run_info"


def test_mcap_profile_channels_qos_and_compression(run):
    path, _ = run
    with path.open("rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert len(summary.channels) == 9  # every topic of the log, registered up front
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "ros2msg" and "/msg/" in schema.name
            qos = parse_qos(channel.metadata["offered_qos_profiles"])
            assert len(qos) == 1 and qos[0].reliability.name == "RELIABLE" and qos[0].history.name == "KEEP_LAST"
            want = "TRANSIENT_LOCAL" if channel.topic in ("/run_info", "/robot_description") else "VOLATILE"
            assert qos[0].durability.name == want
        assert len(summary.chunk_indexes) > 1
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        assert all(c.uncompressed_size <= 256 * 1024 + 64 * 1024 for c in summary.chunk_indexes)
        schema = next(s for s in summary.schemas.values() if s.name == "geometry_msgs/msg/PoseStamped")
        text = schema.data.decode()
        for dep in ("std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose", "geometry_msgs/Point",
                    "geometry_msgs/Quaternion"):
            assert f"\n{'=' * 80}\nMSG: {dep}\n" in text
    # the first chunk already holds the run info and the robot description (1 ms later): a crashed run keeps them
    with path.open("rb") as fh:
        first = next(r for r in StreamReader(fh, emit_chunks=True).records if type(r).__name__ == "Chunk")
    assert first.message_end_time == first.message_start_time + 1_000_000


def test_own_reader_matches_what_was_written(run):
    path, trials = run
    with open_log(path) as log:
        assert log.run_info.experiment == "synthetic_push" and log.run_info.parameters == {"kp": 40.0, "damping": 0.25}
        assert log.mode == "all" and log.decimation == DECIMATION
        assert [t.trial_id for t in log.trials] == list(range(12))
        assert log.outcomes_by_reason() == {"recovered": 8, "base_height": 2, "timeout": 2}
        assert [it.radius for it in log.radius_history()] == [1.0, 0.5]
        steps = log.trajectory_steps()
        for tr in trials:
            traj = tr.result.trajectory
            keep = kept_steps(len(traj), DECIMATION, 100)
            assert steps[tr.trial_id] == len(keep)
            back = log.trajectory(tr.trial_id)
            assert back.names == JOINTS
            np.testing.assert_allclose(back.t, traj.t[keep], atol=1e-9, rtol=0)
            np.testing.assert_array_equal(back.position, traj.position[keep])
            np.testing.assert_array_equal(back.velocity, traj.velocity[keep])
            if traj.effort is None:
                assert back.effort is None
            else:
                np.testing.assert_array_equal(back.effort, traj.effort[keep])
            if traj.base_pose is None:
                assert back.base_pose is None and back.links is None
            else:
                np.testing.assert_array_equal(back.base_pose, traj.base_pose[keep])
                assert back.links == ["base", "leg"] and back.link_parents == ["world", "base"]
                np.testing.assert_array_equal(back.link_transforms, traj.link_transforms[keep])
        assert log.robot_description == URDF
        # the replay iterator: relative times at the recorded pace
        rows = list(log.joint_states(2))
        assert len(rows) == len(kept_steps(len(trials[2].result.trajectory), DECIMATION, 100))
        t, names, pos, vel, eff = rows[1]
        assert math.isclose(t, DECIMATION / 240, abs_tol=1e-9) and names == JOINTS and pos.shape == (12,)
        assert eff.shape == (12,)  # trial 2 has efforts
        assert list(log.joint_states(1))[0][4].shape == (0,)  # trial 1 has none


def test_the_run_result_is_the_last_record_and_rosbags_reads_it(tmp_path):
    """A finished run ends its log with /summary: both ends, the critical disturbance and
    p(r), as the run returned them, readable by an independent reader."""
    from rosbags.highlevel import AnyReader

    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.logs.reader import open_log
    from robustness_ros.core.minrad.run import MinRadRun

    with SerialPool() as pool:
        result = MinRadRun.from_request("analytic_ball", log_mode="trials", log_directory=str(tmp_path),
                                        seed=5).execute(pool)
    with AnyReader([Path(result.log_path)]) as reader:
        (conn,) = [c for c in reader.connections if c.topic == "/summary"]
        ((_, _, raw),) = list(reader.messages(connections=[conn]))
        m = reader.deserialize(raw, conn.msgtype)
    assert m.certified and m.radius_upper == result.radius_upper and m.radius_lower == result.radius
    assert list(m.closest_failure) == list(result.closest_failure) and m.lower_samples == result.lower_samples
    assert list(m.profile_samples) == [r.samples for r in result.profile]
    assert list(m.profile_failures) == [r.failures for r in result.profile]
    with open_log(result.log_path) as log:
        assert log.result["radius_upper"] == result.radius_upper
        assert log.result["critical_direction"] == [float(v) for v in result.critical_direction]
        assert {t.phase for t in log.trials} >= {"origin", "search", "verify"}
