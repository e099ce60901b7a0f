"""Every trial a run executes is in its log: those past a batch's deciding failure too,
marked ``counted: false``, and logging them changes nothing in the result."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from robustness_ros.core.evaluation import ProcessPool, SerialPool
from robustness_ros.core.logs.reader import open_log
from robustness_ros.core.minrad.run import MinRadRun

pytestmark = pytest.mark.timeout(180)

ROOT = Path(__file__).resolve().parents[2]
SEMI_AXES = np.array([80.0, 60.0])  # analytic_ball: recovers iff (a / 80)^2 + (b / 60)^2 <= 1


def run(pool, tmp_path, log_mode: str, **fields):
    request = MinRadRun.from_request("analytic_ball", log_mode=log_mode, log_directory=str(tmp_path), seed=3,
                                     **fields)
    return request.execute(pool)


def logged_trials(path: str) -> list:
    """/trial messages as an independent reader (rosbags) sees them."""
    with AnyReader([Path(path)]) as reader:
        conns = [c for c in reader.connections if c.topic == "/trial"]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]


def same_result(a, b) -> None:
    assert (a.radius, a.radius_upper, a.simulations) == (b.radius, b.radius_upper, b.simulations)
    assert np.array_equal(a.closest_failure, b.closest_failure)
    assert [(h.radius, h.samples_done, h.failures) for h in a.history] == \
        [(h.radius, h.samples_done, h.failures) for h in b.history]


@pytest.mark.parametrize("pool_kind", ["serial", "process", "local"])
def test_every_executed_trial_is_logged_and_the_uncounted_are_marked(tmp_path, pool_kind):
    make = {"serial": SerialPool, "process": lambda: ProcessPool(2), "local": lambda: ProcessPool(2, local=True)}
    with make[pool_kind]() as pool:
        logged = run(pool, tmp_path / "on", "trials")
        unlogged = run(pool, tmp_path / "off", "off")
    with SerialPool() as pool:
        reference = run(pool, tmp_path / "ref", "off")
    same_result(logged, unlogged)
    same_result(logged, reference)  # and the same as one worker's

    trials = logged_trials(logged.log_path)
    counted = [m for m in trials if m.counted]
    assert len(trials) == logged.simulations_total, "a trial that ran is not in the log"
    assert len(counted) == logged.simulations
    assert sorted(m.trial_id for m in trials) == list(range(len(trials)))  # each simulation once
    assert len(trials) > len(counted)  # the vectorised analytic ball runs a batch's trials past its failure
    for m in trials:  # every logged outcome is the trial's true one, counted or not
        inside = float(np.sum((np.asarray(m.physical) / SEMI_AXES) ** 2)) <= 1.0
        assert m.recovered == inside, m.trial_id
    # an uncounted trial lies past a failure of its batch: the batch's counted part ends in one
    by_iteration: dict[int, list] = {}
    for m in trials:
        by_iteration.setdefault(m.iteration, []).append(m)
    for group in by_iteration.values():
        if any(not m.counted for m in group):
            assert not [m for m in group if m.counted][-1].recovered

    with open_log(logged.log_path) as log:  # our reader agrees
        assert [t.counted for t in log.trials] == [m.counted for m in trials]
        assert sum(t.counted for t in log.trials) == logged.simulations
    out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "inspect", logged.log_path, "--trials"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    uncounted = len(trials) - len(counted)
    if uncounted:
        assert f"not counted: {uncounted} of the trials" in out.stdout
    rows = [line.split() for line in out.stdout.splitlines() if line.startswith("  ") and line.split()[0].isdigit()]
    assert sum(row[4] == "no" for row in rows) == uncounted
