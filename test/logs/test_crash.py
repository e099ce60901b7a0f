"""A writer killed mid-run: SIGKILL leaves every finished chunk readable and recover_log
rebuilds a file standard readers open; a plain exit finalises the file (the library's atexit
hook), and so does SIGTERM to a process that makes it unwind the way the `robustness` command
does (the library itself installs no signal handler)."""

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
import contextlib, sys, time
sys.path.insert(0, {root!r})
from test.logs.synth import trajectory, run_info
from robustness_ros.cli.sigterm import exit_on_sigterm
from robustness_ros.core.logs.writer import RunLog
from robustness_ros.core.model.records import TrialRecord
from robustness_ros.core.model.system import TrialResult
log = RunLog({path!r}, run_info(), mode="all", chunk_size=32 * 1024, flush_interval=1000.0)
i = 0
with exit_on_sigterm() if {unwind} else contextlib.nullcontext():
    while True:  # no `with log`, no close(): SIGTERM and exit go through the library's atexit hook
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


def start(path: Path, exit_after: int = 0, unwind: bool = True) -> subprocess.Popen:
    code = CHILD.format(root=str(ROOT), path=str(path), steps=STEPS, exit_after=exit_after, unwind=unwind)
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


def test_sigterm_finalises_the_file_when_the_application_unwinds(tmp_path):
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


def test_the_library_leaves_sigterm_alone(tmp_path):
    """Without an application handler SIGTERM keeps Python's default (die at once): the log
    is torn like after SIGKILL, and recover_log still rebuilds it."""
    path = tmp_path / "default.mcap"
    proc = start(path, unwind=False)
    try:
        seen = wait_for_trials(proc, 25)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
    assert proc.returncode == -signal.SIGTERM, proc.stderr.read()
    with pytest.raises(LogReadError, match="truncated"):
        open_log(path)
    ids = check_trials(recover_log(path).path)
    assert ids == list(range(len(ids))) and len(ids) >= seen - 2


def test_sigterm_to_robustness_minrad_finalises_its_log(tmp_path):
    """The guarantee end to end: `robustness minrad` (with a process pool) killed with
    SIGTERM mid-run exits 143 and leaves a complete log holding the trials it finished."""
    logs = tmp_path / "logs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "robustness_ros.cli", "minrad", "analytic_ball", "--set", "system.settings.sleep=0.01",
         "--samples", "400", "--iterations", "12", "--workers", "2", "--log-mode", "trials", "--log-dir", str(logs),
         "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        deadline = time.monotonic() + 90
        while (on_disk := trials_on_disk(logs)) < 10:  # mid-run: some trials written, the log still open
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "no trials logged"
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err and out == ""
    (path,) = logs.glob("*.mcap")
    with open_log(path) as log:  # complete: no recover needed
        assert log.run_info.experiment == "analytic_ball" and log.mode == "trials"
        assert len(log.trials) >= on_disk and log.trials[0].names == ["push_x", "push_y"]
        assert len(log.iterations) < 12  # it was stopped, not finished



SWALLOWING_FORK = """
import os, signal, sys
sys.argv[0] = "robustness"
from robustness_ros.cli.main import main
fired = []
def before_fork():  # the pool forks its first worker: SIGTERM arrives inside the fork's hooks
    if not fired:
        fired.append(True)
        os.kill(os.getpid(), signal.SIGTERM)
os.register_at_fork(before=before_fork)
sys.exit(main({argv!r}))
"""


def test_sigterm_whose_exception_is_swallowed_still_ends_the_run_143(tmp_path):
    """SIGTERM while the interpreter runs a fork hook: the handler's SystemExit is printed and
    lost there (what logging's at-fork handler did to a worker fork), yet the run stops at its
    next batch, its log is complete and the command exits 143, printing no result."""
    logs = tmp_path / "logs"
    argv = ["minrad", "analytic_ball", "--set", "system.settings.sleep=0.01", "--set", "system.settings.batch=false",
            "--samples", "200", "--iterations", "12", "--workers", "2", "--log-mode", "trials", "--log-dir", str(logs),
            "--quiet"]
    proc = subprocess.run([sys.executable, "-c", SWALLOWING_FORK.format(argv=argv)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert "SystemExit: 143" in proc.stderr, proc.stderr[-3000:]  # the exception was swallowed in the hook
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr[-3000:]
    assert proc.stdout == ""
    (path,) = logs.glob("*.mcap")
    with open_log(path) as log:  # complete: no recover needed
        assert log.run_info.experiment == "analytic_ball"
        assert log.result is not None and len(log.iterations) < 12  # stopped, not finished


def trials_on_disk(directory: Path) -> int:
    """The /trial messages in the complete chunks of the one log in ``directory`` (0: none yet)."""
    from mcap.records import Channel, Message

    from robustness_ros.core.logs.recover import salvage_records

    paths = list(directory.glob("*.mcap"))
    if not paths or paths[0].stat().st_size < 8:
        return 0
    topics, count = {}, 0
    for record in salvage_records(paths[0]):
        if isinstance(record, Channel):
            topics[record.id] = record.topic
        elif isinstance(record, Message):
            count += topics.get(record.channel_id) == "/trial"
    return count


def test_exit_on_sigterm_only_while_inside():
    from robustness_ros.cli.sigterm import exit_on_sigterm

    before = signal.getsignal(signal.SIGTERM)
    if before is not signal.SIG_DFL:
        pytest.skip("this process already handles SIGTERM")
    with exit_on_sigterm():
        assert signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
        with pytest.raises(SystemExit) as exc:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler runs at the next bytecode; never gets here
        assert exc.value.code == 128 + signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_exit_without_close_is_finalised_at_exit(tmp_path):
    path = tmp_path / "exited.mcap"
    proc = start(path, exit_after=5)
    proc.wait(timeout=30)
    assert proc.returncode == 3, proc.stderr.read()
    assert check_trials(path) == list(range(5))
