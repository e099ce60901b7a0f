"""Compiled batches' results as arrays: the records a TrialBatch gives are the ones the
per-trial list had, a job keeps a task's batch as one chunk under the same stop rule, and
what reaches the caller is the same whether it came as arrays or as records."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from robustness_ros.core.evaluation import ExperimentSystemFactory, SerialPool, make_pool
from robustness_ros.core.evaluation.jobs import Job
from robustness_ros.core.evaluation.results import ResultList
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.model.system import TrialResult
from robustness_ros.core.model.trial_batch import TrialBatch, outcomes, reasons, total_wall
from robustness_ros.core.systems import build_system


def batch(recovered, wall=0.25):
    recovered = np.asarray(recovered, dtype=bool)
    codes = np.where(recovered, 0, 4)
    n = len(recovered)
    return TrialBatch(recovered, codes, ["", "nan", "timeout", "far_from_attractor", "over_the_top"],
                      np.arange(n) * 0.5, wall, {"distance": np.linspace(0, 1, n), "converged_step": np.arange(n)})


class Factory:
    key = "f"


def job(n, stop_on_failure=True):
    return Job(Factory(), np.zeros((n, 1)), None, False, stop_on_failure)


def test_a_record_is_built_on_access_with_python_values_and_is_then_the_same_object():
    b = batch([True, False, True])
    r = b[1]
    assert r == TrialResult(False, "over_the_top", 0.5, 0.25, None, {"distance": 0.5, "converged_step": 1})
    assert type(r.info["distance"]) is float and type(r.info["converged_step"]) is int and type(r.recovered) is bool
    assert b[1] is r and b[-2] is r and list(b)[1] is r
    with pytest.raises(IndexError):
        b[3]


def test_slices_share_built_records_and_shared_info_reaches_every_record():
    b = batch([True, True, False, True])
    first = b[0]
    b.share("system_warnings", ["not the expected attractor"])
    assert first.info["system_warnings"] == ["not the expected attractor"]
    part = b[1:3]
    assert isinstance(part, TrialBatch) and len(part) == 2 and part[1].reason == "over_the_top"
    assert part[0].info == {"distance": 1 / 3, "converged_step": 1, "system_warnings": ["not the expected attractor"]}
    assert b[0:1][0] is first


def test_a_batch_pickles_as_arrays_and_compares_equal_to_its_records():
    b = batch(np.arange(1000) % 3 != 0)
    records = [TrialResult(bool(r.recovered), r.reason, r.sim_duration, r.wall_duration, None, dict(r.info))
               for r in batch(np.arange(1000) % 3 != 0)]
    back = pickle.loads(pickle.dumps(b))
    assert back == records and b == records
    assert len(pickle.dumps(b)) < len(pickle.dumps(records))
    assert outcomes(b).tolist() == [r.recovered for r in records] and reasons(b) == [r.reason for r in records]
    assert total_wall(b) == pytest.approx(250.0)


def test_a_job_keeps_a_batch_as_one_chunk_under_the_same_stop_rule():
    j = job(10)
    j.next_chunk(10)
    j.record_results(range(5, 10), batch([True, True, False, True, True]))
    assert j.decided_count == 0 and j.limit() == 7
    j.record_results(range(0, 5), batch([True] * 5))
    assert j.decided() and j.stopped and j.decided_count == 8
    assert [i for i, _ in j.extra().items()] == [8, 9] and j.results[7].reason == "over_the_top"
    pieces = j.results.pieces(0, 8)
    assert [(first, len(p)) for first, p in pieces] == [(0, 5), (5, 3)]


def test_a_batch_overlapping_results_already_there_is_recorded_trial_by_trial():
    j = job(4, stop_on_failure=False)
    j.record_result(2, TrialResult.failure("worker_died"))
    j.record_results(range(0, 4), batch([True, True, True, True]))
    assert j.decided() and j.results[2].reason == "worker_died" and j.results[3].recovered
    assert [(first, type(p).__name__) for first, p in j.results.pieces(0, 4)] == [(0, "list")]


def test_a_result_list_keeps_pieces_and_reads_like_a_list():
    out = ResultList()
    out.append(TrialResult(True))
    out.extend(batch([True, False]))
    out.append(TrialResult.failure("x"))
    assert len(out) == 4 and [r.reason for r in out] == ["", "", "over_the_top", "x"]
    assert out[2].reason == "over_the_top" and out[-1].reason == "x"
    assert [r.reason for r in out[1:3]] == ["", "over_the_top"] and len(out[::2]) == 2
    assert outcomes(out).tolist() == [True, True, False, False]
    assert ResultList() == [] and out == list(out)


@pytest.mark.parametrize("name", ["pendulum", "forced_pendulum"])   # one phase; four (a phase column)
def test_run_batch_gives_exactly_the_records_of_one_trial_at_a_time(name):
    s = build_system(load_experiment(name))
    d = s.space.to_physical(np.random.default_rng(3).uniform(-1, 1, (40, s.space.dim)))
    b = s.run_batch(d)
    assert isinstance(b, TrialBatch)
    one = [s.run_trial(x) for x in d]
    strip = [(r.recovered, r.reason, r.sim_duration, r.info) for r in one]
    assert [(r.recovered, r.reason, r.sim_duration, r.info) for r in b] == strip
    assert any(not r.recovered for r in one) and any(r.recovered for r in one)


def test_a_grid_reaches_the_caller_as_arrays_and_is_the_same_on_one_and_two_workers():
    experiment = load_experiment("pendulum")
    factory = ExperimentSystemFactory.from_experiment(experiment)
    u = np.random.default_rng(0).uniform(-1, 1, (3000, 2))
    points = experiment.space.to_physical(u)
    counted = []
    with SerialPool() as serial:
        ev1 = serial.evaluate(factory, points, stop_on_failure=False,
                              on_results=lambda first, rs: counted.append((first, len(rs))))
    assert all(isinstance(p, TrialBatch) for p in ev1.results.pieces())
    assert sum(n for _, n in counted) == 3000 and counted[0][0] == 0
    with make_pool(2) as pool:
        ev2 = pool.evaluate(factory, points, stop_on_failure=False)
        ev3 = pool.evaluate(factory, points)      # the stop rule: the prefix up to the first failure
    assert outcomes(ev2.results).tolist() == outcomes(ev1.results).tolist()
    assert reasons(ev2.results) == reasons(ev1.results)
    first = int(np.flatnonzero(~outcomes(ev1.results))[0])
    assert len(ev3.results) == first + 1 and not ev3.results[-1].recovered and ev3.first_failure == first
