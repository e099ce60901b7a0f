"""Log modes write what they say; file naming; concurrent writers; optimisation logs."""

from __future__ import annotations

import dataclasses
import re
import threading
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from robustness_ros.core.logs.files import log_file_path
from robustness_ros.core.logs.optimization_log import OptimizationLog
from robustness_ros.core.logs.reader import LogReadError, open_log
from robustness_ros.core.logs.writer import RunLog
from robustness_ros.core.model.experiment import LogConfig

from .synth import DIMS, iteration, make_trials, run_info, write_run


def frames_by_topic(path: Path) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    with AnyReader([path]) as reader:
        for c, _, raw in reader.messages():
            m = reader.deserialize(raw, c.msgtype)
            header = getattr(m, "header", None)  # /robot_description and /tf have none of their own
            out.setdefault(c.topic, set()).add(header.frame_id if header else "")
    return out


@pytest.mark.parametrize("mode", ["trials", "failures", "all"])
def test_modes_write_what_they_say(tmp_path, mode):
    trials = make_trials(9, steps=20)
    path = tmp_path / f"{mode}.mcap"
    log = write_run(path, trials, mode=mode)
    failed = {f"trial_{t.trial_id}" for t in trials if not t.result.recovered}
    every = {f"trial_{t.trial_id}" for t in trials}
    want = {"trials": set(), "failures": failed, "all": every}[mode]
    frames = frames_by_topic(path)
    assert frames["/trial"] == every and frames["/disturbance"] == every  # records always
    assert len(frames["/iteration"]) == 2 and frames["/run_info"] == {"run"}
    assert frames.get("/joint_states", set()) == want
    assert log.record_trajectories is False  # closed
    with open_log(path) as reader:
        assert reader.mode == mode
        recovered = next(t for t in trials if t.result.recovered).trial_id
        if mode == "all":
            assert len(reader.trajectory(recovered)) == 20 + recovered % 4
        else:
            with pytest.raises(LogReadError, match=f"mode '{mode}'"):
                reader.trajectory(recovered)


def test_mode_off_writes_no_file(tmp_path):
    log = RunLog.create(tmp_path / "logs", run_info(), mode="off")
    for t in make_trials(3):
        log.trial(t)
    log.iteration(iteration(0))
    log.close()
    assert log.path is None and not log.record_trajectories
    assert not (tmp_path / "logs").exists()
    assert RunLog.from_config(LogConfig(mode="off", directory=str(tmp_path / "x")), run_info()).path is None
    assert not (tmp_path / "x").exists()


def test_record_trajectories_tells_the_caller_to_record(tmp_path):
    for mode, want in (("trials", False), ("failures", True), ("all", True)):
        with RunLog(tmp_path / f"{mode}.mcap", run_info(), mode=mode) as log:
            assert log.record_trajectories is want


def test_bad_arguments_are_rejected_before_any_file(tmp_path):
    with pytest.raises(ValueError, match="log mode 'everything'"):
        RunLog(tmp_path / "a.mcap", run_info(), mode="everything")
    with pytest.raises(ValueError, match="decimation"):
        RunLog(tmp_path / "a.mcap", run_info(), mode="all", decimation=0)
    assert list(tmp_path.iterdir()) == []


def test_trials_are_named_by_the_logs_dimensions(tmp_path):
    trial = make_trials(1)[0]
    info = run_info()
    del info["disturbance_names"]
    with RunLog(tmp_path / "named.mcap", info, mode="trials", names=["fx", "fy"]) as log:
        log.trial(trial)  # names= gives the names the run info lacks
    with RunLog(tmp_path / "unnamed.mcap", info, mode="trials") as log:
        assert log.names == []
        with pytest.raises(ValueError, match=r"trial 0: 2 normalised and 2 physical disturbance values, but the "
                                             r"log has 0 dimension names"):
            log.trial(trial)
    with open_log(tmp_path / "named.mcap") as reader:
        assert [t.names for t in reader.trials] == [["fx", "fy"]]
    with open_log(tmp_path / "unnamed.mcap") as reader:
        assert reader.trials == []  # the rejected trial wrote nothing
    assert RunLog(tmp_path / "default.mcap", run_info(), mode="trials").names == DIMS


def test_log_file_names_are_unique_and_readable(tmp_path):
    when = datetime(2026, 3, 4, 5, 6, 7, tzinfo=UTC)
    names = [log_file_path(tmp_path / "logs", "laikago push", 3, now=when) for _ in range(3)]
    assert [p.name for p in names] == ["laikago_push-20260304T050607Z-3.mcap", "laikago_push-20260304T050607Z-3-1.mcap",
                                       "laikago_push-20260304T050607Z-3-2.mcap"]
    log = RunLog.from_config(LogConfig(mode="trials", directory=str(tmp_path / "auto")), run_info())
    log.close()
    assert re.fullmatch(r"synthetic_push-\d{8}T\d{6}Z-7\.mcap", log.path.name)
    with open_log(log.path) as reader:
        assert reader.trials == []


def test_concurrent_writers_lose_nothing(tmp_path):
    path = tmp_path / "threads.mcap"
    trials = make_trials(40, steps=30)
    with RunLog(path, run_info(), mode="all", chunk_size=16 * 1024) as log:
        def worker(part):
            for t in part:
                log.trial(t)
        threads = [threading.Thread(target=worker, args=(trials[i::4],)) for i in range(4)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    with open_log(path) as reader:
        assert sorted(t.trial_id for t in reader.trials) == list(range(40))
        for t in trials[::7]:
            np.testing.assert_array_equal(reader.trajectory(t.trial_id).position, t.result.trajectory.position)
    with AnyReader([path]) as r:
        js = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages() if c.topic == "/joint_states"]
    frames = [m.header.frame_id for m in js]
    # each trial's steps are contiguous on the timeline even though threads interleaved
    changes = sum(1 for a, b in zip(frames, frames[1:], strict=False) if a != b)
    assert changes == 39


def test_optimisation_log_has_one_file_per_candidate_and_an_index(tmp_path):
    opt = OptimizationLog(tmp_path, run_info(), mode="failures")
    trials = make_trials(4, steps=10)
    for index, kp in enumerate((10.0, 20.0, 30.0)):
        with opt.candidate(index, {"kp": kp, "damping": 0.1}, generation=index // 2) as log:
            for t in trials:
                log.trial(t)
        opt.record(index, 0.25 * (index + 1), evaluations=len(trials))
    doc = yaml.safe_load((opt.path / "index.yaml").read_text())
    assert opt.path.parent == tmp_path and opt.path.name.startswith("synthetic_push-")
    assert [c["radius"] for c in doc["candidates"]] == [0.25, 0.5, 0.75]
    assert [c["generation"] for c in doc["candidates"]] == [0, 0, 1]
    for c in doc["candidates"]:
        with open_log(opt.path / c["file"]) as reader:
            assert reader.run_info.parameters == c["parameters"]
            assert len(reader.trials) == 4
    with pytest.raises(LogReadError, match="optimisation log directory"):
        open_log(opt.path)


def test_decimation_by_time_is_not_applied_twice(tmp_path):
    from robustness_ros.core.model.experiment import load_experiment

    from .synth import DT, trajectory

    full = make_trials(1, steps=40)[0]  # every step recorded (ODE systems)
    pre = make_trials(1, steps=40)[0]   # recorded every 4th step already (pybullet systems)
    traj = trajectory(40, 0)
    keep = np.arange(0, 40, 4)
    traj.t, traj.position, traj.velocity = traj.t[keep], traj.position[keep], traj.velocity[keep]
    traj.base_pose, traj.effort, traj.link_transforms = traj.base_pose[keep], traj.effort[keep], traj.link_transforms[keep]
    pre.result.trajectory = traj
    with RunLog(tmp_path / "d.mcap", run_info(), mode="all", decimation=4, dt=DT) as log:
        log.trial(full)
        log.trial(dataclasses.replace(pre, trial_id=1))
    with open_log(tmp_path / "d.mcap") as reader:
        a, b = reader.trajectory(0), reader.trajectory(1)
    np.testing.assert_allclose(a.t, np.arange(0, 40, 4) * DT, atol=1e-9)
    np.testing.assert_allclose(b.t, a.t, atol=1e-9)
    np.testing.assert_array_equal(b.position, a.position)
    exp = load_experiment("laikago_push")
    log = RunLog.for_experiment(exp, directory=tmp_path / "exp")
    log.close()
    assert log.mode == exp.log.mode and log.decimation == exp.log.decimation and log.dt == exp.system.dt
    assert log.names == exp.space.names
    with open_log(log.path) as reader:
        assert reader.run_info.experiment == "laikago_push" and "laikago" in reader.run_info.experiment_yaml


def test_inconsistent_trajectory_is_rejected_and_the_log_goes_on(tmp_path):
    import signal

    bad, good = make_trials(2, steps=10)
    bad.result.trajectory.position = bad.result.trajectory.position[:, :5]
    before = signal.getsignal(signal.SIGTERM)
    with RunLog(tmp_path / "s.mcap", run_info(), mode="all") as log:
        assert signal.getsignal(signal.SIGTERM) is before  # the library leaves signals to the application
        with pytest.raises(ValueError, match=r"trial 0: trajectory of 10 steps and 12 names"):
            log.trial(bad)
        log.trial(good)
    assert signal.getsignal(signal.SIGTERM) is before
    with open_log(tmp_path / "s.mcap") as reader:
        assert [t.trial_id for t in reader.trials] == [1]
