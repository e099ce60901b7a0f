"""The dispatcher's policy without workers: the stop rule on out-of-order results, retries
after a worker death, fairness, affinity and chunk sizes."""

from __future__ import annotations

import numpy as np
import pytest

from robustness_ros.core.evaluation.costs import PROBE
from robustness_ros.core.evaluation.jobs import Job
from robustness_ros.core.evaluation.scheduling import AFFINITY, Scheduler
from robustness_ros.core.model.system import TrialResult

OK, FAIL = TrialResult(True), TrialResult.failure("x")


class Factory:
    def __init__(self, key="f"):
        self.key = key


def job(n=10, stop_on_failure=True, key="f", parameters=None):
    return Job(Factory(key), np.zeros((n, 1)), parameters, False, stop_on_failure)


def test_the_prefix_is_decided_by_the_lowest_failure_whatever_order_results_arrive_in():
    j = job(6)
    assert list(j.next_chunk(6)) == [0, 1, 2, 3, 4, 5]
    for index, result in [(4, FAIL), (1, OK), (3, OK), (5, OK)]:
        j.record_result(index, result)
    assert j.decided_count == 0 and not j.decided()
    j.record_result(0, OK)
    assert j.decided_count == 2 and j.limit() == 4
    j.record_result(2, FAIL)  # a lower failure wins
    assert j.decided() and j.decided_count == 3 and j.limit() == 2
    assert not j.has_work()


def test_nothing_at_or_after_a_failure_is_dispatched():
    j = job(10)
    assert list(j.next_chunk(1)) == [0]
    j.record_result(0, FAIL)
    assert j.decided() and not j.has_work() and list(j.next_chunk(5)) == []


def test_without_the_stop_rule_every_trial_is_decided():
    j = job(3, stop_on_failure=False)
    for index in j.next_chunk(3):
        j.record_result(index, FAIL)
    assert j.decided_count == 3 and j.decided()


def test_a_lost_chunk_is_retried_one_by_one_and_a_second_loss_is_worker_died():
    j = job(5, stop_on_failure=False)
    chunk = j.next_chunk(3)
    j.lost(chunk)
    assert [list(j.next_chunk(3)) for _ in range(3)] == [[0], [1], [2]]  # retries go first, alone
    assert list(j.next_chunk(3)) == [3, 4]
    j.lost(range(1, 2))
    assert j.results[1].reason == "worker_died" and j.attempts == {0: 1, 1: 2, 2: 1}


def test_a_trial_never_sent_is_dispatched_again_without_counting_an_attempt():
    j = job(3)
    j.unsent(j.next_chunk(1))
    assert list(j.next_chunk(1)) == [0] and j.attempts == {}


def test_the_least_served_job_goes_first():
    s = Scheduler(workers=2)
    big, small = job(20, key="big"), job(2, key="small")
    for _ in range(4):
        s.next_task([big], None)
    picked, indices = s.next_task([big, small], None)
    assert picked is small and list(indices) == [0]


def test_a_worker_stays_with_the_system_it_holds_while_that_job_is_not_too_far_ahead():
    s = Scheduler(workers=1)
    a, b = job(50, parameters={"k": 1.0}), job(50, parameters={"k": 2.0})
    for _ in range(AFFINITY):
        picked, _ = s.next_task([a, b], a.state)
        assert picked is a
    picked, _ = s.next_task([a, b], a.state)  # AFFINITY * workers ahead: the other job's turn
    assert picked is b


def test_batch_systems_go_in_one_chunk_per_worker_fixed_at_the_jobs_first_dispatch():
    s = Scheduler(workers=3)
    j = job(10, stop_on_failure=False)
    assert len(s.next_task([j], None)[1]) == 1  # not known yet: one trial
    s.learn("f", True)
    assert s.is_batch("f") is True
    # one share per worker of what was left when chunks began, ceil(9 / 3): no shrinking tail
    assert [len(s.next_task([j], None)[1]) for _ in range(3)] == [3, 3, 3]
    assert s.next_task([j], None) is None
    k = job(7, key="g")
    s.learn("g", True)
    assert [list(s.next_task([k], None)[1]) for _ in range(3)] == [[0, 1, 2], [3, 4, 5], [6]]


def test_a_retried_chunk_trial_still_goes_alone():
    s = Scheduler(workers=2)
    s.learn("f", True)
    j = job(8, stop_on_failure=False)
    first = s.next_task([j], None)[1]
    j.lost(first)
    assert [list(s.next_task([j], None)[1]) for _ in range(2)] == [[0], [1]]


def measured(s: Scheduler, key: str, seconds_per_trial: float) -> None:
    s.costs.observe(key, [TrialResult(True, wall_duration=seconds_per_trial)])


def test_the_caller_keeps_cheap_jobs_and_a_last_task_nothing_else_waits_for():
    s = Scheduler(workers=2, local=True)
    s.workers_started = True  # (before they exist a split also pays their start: a test below)
    s.costs.overhead = 1e-3
    cheap, costly = job(16, key="cheap"), job(16, key="costly")
    measured(s, "cheap", 1e-5)    # 16 trials: 0.16 ms, below 4 overheads
    measured(s, "costly", 0.05)   # 16 trials: 0.8 s
    assert s.is_local(cheap, [cheap]) and not s.is_local(costly, [costly])
    assert s.next_task([cheap], None) is None  # workers do not take it
    assert list(s.take_local(cheap, [cheap])) == [0]  # one by one: the stop rule can end it early
    single = job(1, key="costly")
    assert s.is_local(single, [single])           # one task, nothing else waiting: no worker pays
    assert not s.is_local(single, [single, costly])  # other work waits: workers take it
    unknown = job(16, key="new")
    assert s.is_local(unknown, [unknown])         # never measured: its first trial measures it here
    s.learn("new-batch", True)
    sphere = job(16, key="new-batch")
    assert s.is_local(sphere, [sphere])  # a small first batch measures the BatchSystem here
    grid = job(1000, key="new-batch")
    assert s.is_local(grid, [grid])  # a large one too: measured here before it is split (next test)
    s.learn("costly", True)
    batch = job(40, key="costly")
    assert s.tasks_left(batch) == 2 and not s.is_local(batch, [batch])
    measured(s, "batchy", 1e-6)
    s.learn("batchy", True)
    small = job(40, key="batchy")
    assert list(s.take_local(small, [small])) == list(range(40))  # a BatchSystem's all at once


def test_a_compiled_grid_is_measured_on_a_prefix_and_stays_in_the_caller_unless_a_split_pays():
    """A BatchSystem measured on one trial only (call overhead, not trial cost) runs a PROBE
    prefix in the caller first; a 10,000-trial grid of 15 us trials then stays there: the
    second core would save 75 ms, less than sending 10,000 results back and forking the workers."""
    s = Scheduler(workers=2, local=True)
    s.learn("grid", True)
    s.costs.observe("grid", [TrialResult(True, wall_duration=100e-6)])  # one trial: mostly the call
    grid = job(10_000, key="grid")
    assert s.is_local(grid, [grid]) and len(s.take_local(grid, [grid])) == PROBE
    s.costs.observe("grid", [TrialResult(True, wall_duration=(100e-6 + 15e-6 * PROBE) / PROBE)] * PROBE)
    assert s.costs.batch("grid") == pytest.approx((85e-6, 15e-6), rel=0.05)
    assert s.is_local(grid, [grid])  # the rest in one batch here
    costly = job(10_000, key="costly-grid")
    s.learn("costly-grid", True)
    for n in (1, PROBE):
        s.costs.observe("costly-grid", [TrialResult(True, wall_duration=1e-3)] * n)  # 1 ms trials
    assert not s.is_local(costly, [costly])  # 5 s saved: split


def test_without_local_or_after_a_worker_death_nothing_runs_in_the_caller():
    s = Scheduler(workers=2)
    one = job(1)
    assert not s.is_local(one, [one])
    s = Scheduler(workers=2, local=True)
    s.costs.mark_unsafe("f")
    assert not s.is_local(one, [one])
    s = Scheduler(workers=2, local=True)
    j = job(3)
    j.lost(j.next_chunk(1))
    assert not s.is_local(j, [j])  # a retried trial goes to a worker


def test_measured_costs_fit_what_results_report():
    s = Scheduler(workers=2)
    s.costs.observe("f", [TrialResult(True, wall_duration=0.01)] * 4, elapsed=0.0412)
    assert s.costs.trial("f") == pytest.approx(0.01) and s.costs.batch("f") == pytest.approx((0.0, 0.01))
    assert 0.0 < s.costs.overhead < 0.0012 + 1e-9
    # a vectorised batch: 80 ms whatever its size, plus 1 ms per trial
    for n in (1, 32, 16, 16):
        s.costs.observe("v", [TrialResult(True, wall_duration=(0.08 + 0.001 * n) / n)] * n)
    assert s.costs.batch("v") == pytest.approx((0.08, 0.001))


def test_a_batch_whose_cost_is_mostly_per_step_stays_in_the_caller():
    """Splitting 32 trials of a+bn = 80 ms + 32 ms saves 16 ms of 112: not worth a second core."""
    s = Scheduler(workers=2, local=True)
    s.learn("v", True)
    for n in (1, 32):
        s.costs.observe("v", [TrialResult(True, wall_duration=(0.08 + 0.001 * n) / n)] * n)
    sphere = job(32, key="v")
    assert s.is_local(sphere, [sphere])
    grid = job(10_000, key="v")  # 10 s of trials: half of it saved
    assert not s.is_local(grid, [grid])


def test_a_large_batch_job_runs_in_the_caller_in_doubling_pieces_until_a_split_pays():
    """The first rows of a grid can cost far less than its middle (the pendulum's go over the
    top at once): the caller takes growing pieces and asks the rule again after each, so a
    grid measured cheap at first is split once its real cost shows."""
    from robustness_ros.core.model.trial_batch import TrialBatch

    def batch_of(n, per_trial):
        return TrialBatch(np.ones(n, bool), np.zeros(n, int), [""], np.zeros(n), per_trial)

    s = Scheduler(workers=2, local=True)
    s.learn("grid", True)
    grid = job(160_000, key="grid", stop_on_failure=False)
    sizes = []
    for per_trial in (1e-6, 1e-6, 1e-6, 1e-6):        # the cheap first rows
        piece = s.take_local(grid, [grid])
        sizes.append(len(piece))
        s.costs.observe("grid", batch_of(len(piece), per_trial))
    assert sizes == [PROBE, 2 * PROBE, 4 * PROBE, 8 * PROBE]   # two probe sizes, then twice the last
    assert s.is_local(grid, [grid])                         # 1 us trials: 80 ms saved is not worth a split
    expensive = 0
    while (piece := s.take_local(grid, [grid])) is not None:
        s.costs.observe("grid", batch_of(len(piece), 25e-6))   # the middle of the grid
        expensive += 1
    assert 1 <= expensive <= 3 and grid.next_index < 10_000    # split after a few thousand trials
    assert not s.is_local(grid, [grid]) and s.next_task([grid], None) is not None
