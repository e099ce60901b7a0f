"""The dispatcher's policy without workers: the stop rule on out-of-order results, retries
after a worker death, fairness, affinity and chunk sizes."""

from __future__ import annotations

import numpy as np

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


def test_batch_systems_go_in_shares_of_what_is_left_once_known():
    s = Scheduler(workers=3)
    j = job(10, stop_on_failure=False)
    assert len(s.next_task([j], None)[1]) == 1  # not known yet: one trial
    s.learn("f", True)
    assert s.is_batch("f") is True
    # each task takes a worker's share of what is left: ceil(9 / 3), ceil(6 / 3), ceil(4 / 3), ...
    assert [len(s.next_task([j], None)[1]) for _ in range(5)] == [3, 2, 2, 1, 1]
    assert s.next_task([j], None) is None
