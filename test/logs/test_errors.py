"""Bad input gives one clear error naming the file; setup problems fail at the start of a run;
a disk that fills up mid-run does not lose the run."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from robustness_ros.core.logs.files import LogSetupError, check_writable
from robustness_ros.core.logs.reader import LogReadError, open_log
from robustness_ros.core.logs.recover import recover_log
from robustness_ros.core.logs.writer import RunLog

from .synth import make_trials, run_info, write_run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("err") / "small.mcap"
    write_run(path, make_trials(4, steps=12), mode="all", chunk_size=4096)
    return path


def test_missing_empty_garbage_and_directory(tmp_path):
    with pytest.raises(LogReadError, match=r"nope\.mcap: no such file"):
        open_log(tmp_path / "nope.mcap")
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(LogReadError, match=r"empty\.mcap: not an MCAP file \(it is empty\)"):
        open_log(tmp_path / "empty.mcap")
    (tmp_path / "text.mcap").write_text("hello, not a log\n" * 20)
    with pytest.raises(LogReadError, match=r"text\.mcap: not an MCAP file"):
        open_log(tmp_path / "text.mcap")
    with pytest.raises(LogReadError, match="is a directory"):
        open_log(tmp_path)
    with pytest.raises(LogReadError, match="not an MCAP file.*nothing to recover"):
        recover_log(tmp_path / "text.mcap")


def test_every_truncation_is_a_clear_error_and_recoverable(small_log, tmp_path):
    data = small_log.read_bytes()
    cuts = list(range(0, len(data) - 1, max(1, len(data) // 60))) + [len(data) - 1, len(data) - 8]
    for cut in cuts:
        path = tmp_path / f"cut{cut}.mcap"
        path.write_bytes(data[:cut])
        with pytest.raises(LogReadError) as err:
            open_log(path)
        msg = str(err.value)
        assert str(path) in msg and "\n" not in msg
        if cut >= 8:
            assert "truncated" in msg and "robustness recover" in msg
            report = recover_log(path, tmp_path / f"fixed{cut}.mcap")  # never raises for an MCAP prefix
            assert report.path.exists()


def test_corrupt_chunk_is_a_clear_error(small_log, tmp_path):
    with small_log.open("rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    middle = chunks[len(chunks) // 2]  # damage the compressed data of a chunk in the middle
    data = bytearray(small_log.read_bytes())
    at = middle.chunk_start_offset + middle.chunk_length - middle.compressed_size // 2
    data[at:at + 16] = bytes(b ^ 0x5A for b in data[at:at + 16])
    path = tmp_path / "corrupt.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(LogReadError, match="corrupt") as err:
        with open_log(path) as log:
            for t in log.trials:
                log.trajectory(t.trial_id)
    assert str(path) in str(err.value)


def test_foreign_mcap_is_not_a_run_log(tmp_path):
    path = tmp_path / "foreign.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        cid = w.register_channel("/chatter", "cdr", sid)
        w.add_message(cid, 1, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00", 1)
        w.finish()
    with pytest.raises(LogReadError, match=r"not a robustness_ros run log .*'/chatter'"):
        open_log(path)


def test_unknown_trial_is_a_clear_error(small_log):
    with open_log(small_log) as log, pytest.raises(LogReadError, match=r"no trial 99 .*trial ids: 0\.\.3"):
        log.trajectory(99)


def test_unwritable_directory_fails_at_start(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    with pytest.raises(LogSetupError, match=r"a_file/logs: cannot create it"):
        check_writable(blocker / "logs")
    with pytest.raises(LogSetupError, match="exists and is not a directory"):
        RunLog.check_writable(blocker)
    assert RunLog.check_writable(tmp_path / "new" / "logs").is_dir()
    with pytest.raises(LogSetupError, match="a_file"):
        RunLog(blocker / "run.mcap", run_info(), mode="all")
    with pytest.raises(LogSetupError, match="a_file"):
        RunLog.create(blocker / "logs", run_info(), mode="trials")


def test_too_little_free_space_fails_at_start(tmp_path):
    with pytest.raises(LogSetupError, match=r"MiB free, a log needs at least"):
        RunLog(tmp_path / "run.mcap", run_info(), mode="all", min_free_bytes=2**62)
    assert not (tmp_path / "run.mcap").exists()


CHILD_FSIZE = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes beyond the limit fail with EFBIG, as on a full disk
sys.path.insert(0, {root!r})
from test.logs.synth import make_trials, run_info
from robustness_ros.core.logs.files import LogSetupError
from robustness_ros.core.logs.writer import RunLog
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
try:
    log = RunLog({path!r}, run_info(), mode="all", chunk_size=16 * 1024, min_free_bytes=0)
except LogSetupError as exc:
    print("SETUP", exc)
    sys.exit(0)
for t in make_trials(60, steps=40):
    log.trial(t)  # the run goes on
log.close()
print("DONE", type(log.error).__name__, log.error.errno, log.stats.trials)
"""


def run_child(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))


def test_disk_full_at_start_is_a_setup_error(tmp_path):
    proc = run_child(textwrap.dedent(CHILD_FSIZE.format(root=str(ROOT), limit=100, path=str(tmp_path / "run.mcap"))))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("SETUP log ") and "File too large" in proc.stdout


def test_disk_full_mid_run_keeps_the_run_and_what_was_written(tmp_path):
    path = tmp_path / "run.mcap"
    proc = run_child(textwrap.dedent(CHILD_FSIZE.format(root=str(ROOT), limit=200_000, path=str(path))))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() [:3] == ["DONE", "OSError", "27"]  # EFBIG, and every trial ran
    assert "writing failed" in proc.stderr and "robustness recover" in proc.stderr
    assert 0 < path.stat().st_size <= 200_000
    with pytest.raises(LogReadError, match="truncated"):
        open_log(path)
    report = recover_log(path)
    with open_log(report.path) as log:
        ids = [t.trial_id for t in log.trials]
        assert ids == list(range(len(ids))) and len(ids) >= 2
        assert len(log.trajectory(ids[-1])) == 40 + ids[-1] % 4
