"""Evaluation pool: parallel = serial, stop-on-failure, cancel, faults become failures with
a reason, a killed worker is replaced without changing results, nothing leaks."""

import multiprocessing
import os
import signal
import threading
import time

import numpy as np
import pytest

from robustness_ros.core.evaluation import CallableSystemFactory, ExperimentSystemFactory, ProcessPool, SerialPool
from robustness_ros.core.model.experiment import ExperimentError, load_experiment
from robustness_ros.core.model.spaces import Dimension, DisturbanceSpace

SPACE = DisturbanceSpace([Dimension("a", -1.0, 1.0), Dimension("b", -1.0, 1.0)])
POINTS = np.random.default_rng(0).uniform(-1, 1, size=(30, 2))
# analytic_ball: recovers iff (a / 80)^2 + (b / 60)^2 <= scale^2 in newtons
PHYSICAL = POINTS * np.array([200.0, 100.0])


def truth(points, scale=1.0):
    return list(np.sum((points / (scale * np.array([80.0, 60.0]))) ** 2, axis=1) <= 1.0)


def slow_inside(s):
    time.sleep(0.15)
    return bool(np.sum(s ** 2) <= 0.5)


def raises(s):
    if s[0] > 0:
        raise RuntimeError("boom at a > 0")
    return True


def returns_nan(s):
    return float("nan")


def dies_when_positive(s):
    if s[0] > 0:
        os.kill(os.getpid(), signal.SIGKILL)
    return True


def hangs(s):
    time.sleep(30 if s[0] > 0 else 0)
    return True


@pytest.fixture(scope="module")
def pool():
    with ProcessPool(2) as p:
        yield p


@pytest.fixture(scope="module")
def factory():
    return ExperimentSystemFactory.from_experiment(load_experiment("analytic_ball", {"system.settings.batch": False}))


def flags(ev):
    return [r.recovered for r in ev.results]


def test_parallel_equals_serial_and_parameters_apply(pool, factory):
    with SerialPool() as serial:
        for scale in (1.0, 1.5, 1.0):  # parameters change, then change back
            want = truth(PHYSICAL, scale)
            s = serial.evaluate(factory, PHYSICAL, parameters={"scale": scale}, stop_on_failure=False)
            p = pool.evaluate(factory, PHYSICAL, parameters={"scale": scale}, stop_on_failure=False)
            assert flags(s) == flags(p) == want
            assert p.executed == len(PHYSICAL)


def test_stop_on_failure_returns_the_prefix_to_the_first_failure(pool, factory):
    want = truth(PHYSICAL)
    first = want.index(False)
    seen = []
    ev = pool.evaluate(factory, PHYSICAL, on_result=lambda i, r: seen.append(i))
    assert flags(ev) == want[: first + 1]
    assert seen == list(range(first + 1))
    assert ev.first_failure == first
    with SerialPool() as serial:
        assert flags(serial.evaluate(factory, PHYSICAL)) == flags(ev)


def test_concurrent_callers_share_the_workers_and_get_their_own_results(pool, factory):
    out = {}

    def goal(scale):
        out[scale] = flags(pool.evaluate(factory, PHYSICAL, parameters={"scale": scale}, stop_on_failure=False))

    threads = [threading.Thread(target=goal, args=(s,)) for s in (0.8, 1.2, 1.6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert {s: out[s] for s in out} == {s: truth(PHYSICAL, s) for s in (0.8, 1.2, 1.6)}
    assert len(pool.worker_pids()) == 2


def test_cancel_returns_promptly_with_partial_results(pool):
    fac = CallableSystemFactory(SPACE, slow_inside)
    start = time.monotonic()
    ev = pool.evaluate(fac, np.zeros((40, 2)), stop_on_failure=False,
                       should_stop=lambda: time.monotonic() - start > 0.5)
    assert ev.cancelled
    assert time.monotonic() - start < 1.5  # 40 trials would take 3 s on two workers
    assert 0 < len(ev.results) < 40


def test_exceptions_and_nan_are_failures_with_reasons(pool):
    pts = np.array([[-0.5, 0.0], [0.5, 0.0]])
    for p in (pool, SerialPool()):
        ev = p.evaluate(CallableSystemFactory(SPACE, raises), pts, stop_on_failure=False)
        assert flags(ev) == [True, False]
        assert ev.results[1].reason.startswith("exception: RuntimeError: boom")
        ev = p.evaluate(CallableSystemFactory(SPACE, returns_nan), pts[:1])
        assert ev.results[0].reason == "nan"


def test_a_worker_killed_mid_trial_is_replaced_and_results_unchanged(pool):
    fac = CallableSystemFactory(SPACE, slow_inside)
    pts = np.random.default_rng(1).uniform(-1, 1, size=(12, 2))
    want = [bool(np.sum(p ** 2) <= 0.5) for p in pts]
    before = pool.replaced
    victim = pool.worker_pids()[0]
    killer = threading.Timer(0.3, os.kill, args=(victim, signal.SIGKILL))
    killer.start()
    ev = pool.evaluate(fac, pts, stop_on_failure=False)
    killer.join()
    assert flags(ev) == want
    assert pool.replaced == before + 1 and victim not in pool.worker_pids()


def test_a_trial_that_kills_its_worker_twice_is_worker_died():
    with ProcessPool(2) as p:
        ev = p.evaluate(CallableSystemFactory(SPACE, dies_when_positive), np.array([[-0.5, 0], [0.5, 0]]),
                        stop_on_failure=False)
        assert flags(ev) == [True, False]
        assert ev.results[1].reason == "worker_died"
        assert p.replaced == 2
        # the replacements work
        assert flags(p.evaluate(CallableSystemFactory(SPACE, dies_when_positive), np.array([[-0.1, 0]]))) == [True]


def test_hung_trial_is_killed_as_timeout_wall_and_nothing_leaks():
    start = time.monotonic()
    with ProcessPool(2, trial_timeout=0.5) as p:
        pids = p.worker_pids()
        ev = p.evaluate(CallableSystemFactory(SPACE, hangs), np.array([[-0.5, 0], [0.5, 0]]), stop_on_failure=False)
        assert flags(ev) == [True, False] and ev.results[1].reason == "timeout_wall"
        pids += p.worker_pids()
    assert time.monotonic() - start < 10
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    assert not [c for c in multiprocessing.active_children() if c.name == "robustness-worker"
                and c.pid in pids]


def test_a_bad_experiment_raises_in_the_caller(pool):
    bad = ExperimentSystemFactory.from_experiment(load_experiment("analytic_ball"))
    bad.raw = {**bad.raw, "system": {**bad.raw["system"], "settings": {"semi_axes": [1.0]}}}
    bad.key = ("experiment", "bad")
    with pytest.raises(ExperimentError, match="system.settings.semi_axes"):
        pool.evaluate(bad, PHYSICAL[:2])
    with SerialPool() as serial, pytest.raises(ExperimentError, match="system.settings.semi_axes"):
        serial.evaluate(bad, PHYSICAL[:2])


def test_closed_pool_refuses_work():
    p = ProcessPool(1)
    p.close()
    with pytest.raises(RuntimeError, match="closed"):
        p.evaluate(CallableSystemFactory(SPACE, slow_inside), np.zeros((1, 2)))


def test_an_unpicklable_function_is_a_clear_error_not_a_hang(pool):
    with pytest.raises(RuntimeError, match="picklable"):
        pool.evaluate(CallableSystemFactory(SPACE, lambda s: True), np.zeros((2, 2)))
    assert flags(pool.evaluate(CallableSystemFactory(SPACE, slow_inside), np.zeros((1, 2)))) == [True]


def test_batch_systems_go_in_chunks_with_the_same_outcomes(pool):
    batch = ExperimentSystemFactory.from_experiment(load_experiment("analytic_ball"))  # has run_batch
    for _ in range(2):  # the first call teaches the pool that the system is vectorised
        assert flags(pool.evaluate(batch, PHYSICAL, stop_on_failure=False)) == truth(PHYSICAL)
        want = truth(PHYSICAL)
        assert flags(pool.evaluate(batch, PHYSICAL)) == want[: want.index(False) + 1]
    assert pool.scheduler.is_batch(batch.key) is True


def test_dispatch_is_fair_a_later_small_job_does_not_wait_for_a_big_one(pool):
    fac = CallableSystemFactory(SPACE, slow_inside)
    done = {}

    def big():
        pool.evaluate(fac, np.zeros((16, 2)), stop_on_failure=False)  # 16 x 0.15 s / 2 workers = 1.2 s
        done["big"] = time.monotonic()

    t = threading.Thread(target=big)
    t.start()
    time.sleep(0.2)
    pool.evaluate(fac, np.zeros((2, 2)), stop_on_failure=False)
    done["small"] = time.monotonic()
    t.join(10)
    assert done["small"] < done["big"] - 0.3  # round-robin: the small job got workers at once


class CountingSystem:
    """Counts set_parameters calls (a re-settle in a real system) and reports them per trial."""

    space = SPACE

    def __init__(self):
        self.calls = 0

    def set_parameters(self, values):
        self.calls += 1

    def run_trial(self, disturbance, record=False):
        time.sleep(0.02)
        from robustness_ros.core.model.system import TrialResult
        return TrialResult(True, info={"calls": self.calls, "pid": os.getpid()})


class CountingFactory:
    key = ("test", "counting")

    def __call__(self):
        return CountingSystem()


def test_interleaved_goals_do_not_reapply_parameters_on_every_trial(pool):
    results = {}

    def goal(value):
        results[value] = pool.evaluate(CountingFactory(), np.zeros((20, 2)), parameters={"k": value},
                                       stop_on_failure=False).results

    threads = [threading.Thread(target=goal, args=(v,)) for v in (1.0, 2.0, 3.0)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(20)
    calls = {}
    for rs in results.values():
        for r in rs:
            calls[r.info["pid"]] = max(calls.get(r.info["pid"], 0), r.info["calls"])
    # measured: ~60 switches for 60 trials without worker affinity, ~10 with it
    assert len(results) == 3 and all(len(r) == 20 for r in results.values())
    assert sum(calls.values()) <= 20, calls
