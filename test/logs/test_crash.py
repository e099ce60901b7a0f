"""A writer killed mid-run: SIGKILL leaves every finished chunk readable and recover_log
rebuilds a file standard readers open; SIGTERM and a plain exit finalise the file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from robustness_ros.core.logs.reader import LogReadError, open_log
from robustness_ros.core.logs.recover import recover_log

from .synth import JOINTS, trajectory

ROOT = Path(__file__).resolve().parents[2]
STEPS = 60

CHILD = """
import sys, time
sys.path.insert(0, {root!r})
from test.logs.synth import trajectory, run_info
from robustness_ros.core.logs.writer import RunLog
from robustness_ros.core.model.records import TrialRecord
from robustness_ros.core.model.system import TrialResult
log = RunLog({path!r}, run_info(), mode="all", chunk_size=32 * 1024, flush_interval=1000.0)
i = 0
while True:  # no `with`, no close(): SIGTERM and exit go through the module's exit hooks
    traj = trajectory({steps}, i)
    log.trial(TrialRecord(i, i // 8, 0.5, [0.1, 0.2], [10.0, 16.0],
                          TrialResult(recovered=i % 2 == 0, reason="" if i % 2 == 0 else "base_height",
                                      sim_duration=float(traj.t[-1]), trajectory=traj)))
    print(i, flush=True)
    i += 1
    if {exit_after} and i == {exit_after}:
        sys.exit(3)
    time.sleep(0.002)
"""


def start(path: Path, exit_after: int = 0) -> subprocess.Popen:
    code = CHILD.format(root=str(ROOT), path=str(path), steps=STEPS, exit_after=exit_after)
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)))


def wait_for_trials(proc: subprocess.Popen, n: int, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    last = -1
    while last + 1 < n:
        assert time.monotonic() < deadline, "writer too slow"
        line = proc.stdout.readline()
        assert line, proc.stderr.read()
        last = int(line)
    return last + 1


def check_trials(path: Path) -> list[int]:
    """Every trial in the file is complete and holds the values written; returns the ids."""
    with AnyReader([path]) as reader:
        ids, steps = [], {}
        for c, _, raw in reader.messages():
            m = reader.deserialize(raw, c.msgtype)
            if c.topic == "/trial":
                ids.append(m.trial_id)
            elif c.topic == "/joint_states":
                steps.setdefault(m.header.frame_id, []).append(m)
    for i in ids:
        got = steps[f"trial_{i}"]
        assert len(got) == STEPS
        want = trajectory(STEPS, i)
        assert list(got[0].name) == JOINTS
        np.testing.assert_array_equal(np.array([m.position for m in got]), want.position)
    return ids


def test_sigkill_then_recover_keeps_every_finished_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = start(path)
    try:
        seen = wait_for_trials(proc, 25)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    with pytest.raises(LogReadError, match="truncated.*robustness recover"):
        open_log(path)
    report = recover_log(path)
    assert report.path == tmp_path / "killed.recovered.mcap" and not report.was_complete
    assert report.chunks >= 20
    ids = check_trials(report.path)
    # a trial is ~1.3 chunks here: at most the chunk in progress (and the trial in it) is lost
    assert ids == list(range(len(ids))) and len(ids) >= seen - 2
    with open_log(report.path) as log:
        assert log.run_info.experiment == "synthetic_push"
        assert [t.trial_id for t in log.trials] == ids
        np.testing.assert_array_equal(log.trajectory(ids[-1]).position, trajectory(STEPS, ids[-1]).position)
    # recovering in place works too and gives the same content
    again = recover_log(path, path)
    assert again.path == path and check_trials(path) == ids


def test_sigterm_finalises_the_file(tmp_path):
    path = tmp_path / "terminated.mcap"
    proc = start(path)
    try:
        seen = wait_for_trials(proc, 10)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr.read()
    with open_log(path) as log:  # complete: no recover needed
        assert len(log.trials) >= seen
    assert check_trials(path)[: seen] == list(range(seen))


def test_exit_without_close_is_finalised_at_exit(tmp_path):
    path = tmp_path / "exited.mcap"
    proc = start(path, exit_after=5)
    proc.wait(timeout=30)
    assert proc.returncode == 3, proc.stderr.read()
    assert check_trials(path) == list(range(5))
