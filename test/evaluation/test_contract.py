"""The evaluation pool contract, the same for every backend (serial, process, ray): results
in order, the stop-on-first-failure prefix independent of workers and timing, on_result in
index order in the calling thread, concurrent callers, cancel, faults as failures with a
reason, worker deaths retried once, trial timeouts, build errors raised in the caller."""

from __future__ import annotations

import functools
import multiprocessing
import os
import threading
import time

import numpy as np
import pytest

from robustness_ros.core.evaluation import (
    CallableSystemFactory,
    ExperimentSystemFactory,
    PoolError,
    ProcessPool,
    SerialPool,
)
from robustness_ros.core.model.experiment import ExperimentError, load_experiment

from .helpers import (
    SPACE,
    CountingFactory,
    dies_when_positive,
    fails_or_hangs,
    gone,
    hangs,
    inside,
    locked_inside,
    raises,
    returns_nan,
    returns_text,
    slow_inside,
)

pytestmark = pytest.mark.timeout(120)

POINTS = np.random.default_rng(0).uniform(-1, 1, size=(30, 2))
PHYSICAL = POINTS * np.array([200.0, 100.0])  # analytic_ball: recovers iff (a / 80)^2 + (b / 60)^2 <= scale^2
RAY_TIMEOUT = 2.0  # s, the Ray pool's trial_timeout (one Ray instance per module: one pool for every test)

ALL = ["serial", "process", "local", pytest.param("ray", marks=pytest.mark.ray)]
PARALLEL = ["process", pytest.param("ray", marks=pytest.mark.ray)]  # workers in other processes


def truth(points, scale=1.0):
    return list(np.sum((points / (scale * np.array([80.0, 60.0]))) ** 2, axis=1) <= 1.0)


def flags(ev):
    return [r.recovered for r in ev.results]


def ball(**overrides):
    return ExperimentSystemFactory.from_experiment(load_experiment("analytic_ball", overrides))


@pytest.fixture(scope="module")
def serial_pool():
    with SerialPool() as p:
        yield p


@pytest.fixture(scope="module")
def process_pool():
    with ProcessPool(2) as p:
        yield p


@pytest.fixture(scope="module")
def local_pool():
    """Processes forked on demand; the caller runs what workers would not pay for (make_pool's)."""
    with ProcessPool(2, local=True) as p:
        yield p


@pytest.fixture(scope="module")
def ray_pool():
    pytest.importorskip("ray")
    from robustness_ros.core.evaluation.ray_backend import RayPool

    with RayPool(2, trial_timeout=RAY_TIMEOUT) as p:
        yield p


@pytest.fixture
def pool(request):
    return request.getfixturevalue(f"{request.param}_pool")


@pytest.fixture(scope="module")
def reference():
    """The serial pool's answers, the reference every backend must give."""
    return SerialPool()


# -- results ------------------------------------------------------------------


@pytest.mark.parametrize("pool", ALL, indirect=True)
def test_results_are_in_order_and_parameters_apply(pool):
    factory = ball(**{"system.settings.batch": False})
    for scale in (1.0, 1.5, 1.0):  # parameters change, then change back
        ev = pool.evaluate(factory, PHYSICAL, parameters={"scale": scale}, stop_on_failure=False)
        assert flags(ev) == truth(PHYSICAL, scale)
        assert ev.executed == len(PHYSICAL) and not ev.cancelled


@pytest.mark.parametrize("pool", ALL, indirect=True)
@pytest.mark.parametrize("batch", [False, True])
def test_stop_on_failure_returns_the_prefix_to_the_first_failure_like_serial(pool, reference, batch):
    factory = ball(**{"system.settings.batch": batch})
    want = truth(PHYSICAL)
    first = want.index(False)
    seen, threads = [], set()

    def on_result(i, r):
        seen.append(i)
        threads.add(threading.get_ident())

    for _ in range(2):  # the second time a BatchSystem's trials go in chunks
        seen.clear()
        ev = pool.evaluate(factory, PHYSICAL, on_result=on_result)
        assert flags(ev) == want[: first + 1] == flags(reference.evaluate(factory, PHYSICAL))
        assert seen == list(range(first + 1)) and ev.first_failure == first
        assert ev.results[first].reason == "outside_ellipsoid"
        assert ev.executed >= first + 1
    assert threads == {threading.get_ident()}
    assert flags(pool.evaluate(factory, PHYSICAL, stop_on_failure=False)) == want
    assert pool.scheduler.is_batch(factory.key) is batch


@pytest.mark.parametrize("pool", ALL, indirect=True)
def test_trials_after_the_deciding_failure_are_not_run(pool):
    factory = ball(**{"system.settings.batch": False, "system.settings.sleep": 0.05})
    points = np.array([[10.0, 0.0], [0.0, 10.0], [190.0, 0.0]] + [[5.0, 5.0]] * 20)  # index 2 fails
    ev = pool.evaluate(factory, points)
    assert flags(ev) == [True, True, False]
    # without the rule all 23 run; with it at most what other workers took before the failure
    # came back (a generous bound: a worker starved on a busy machine lets the others run ahead)
    assert ev.executed <= 3 + 3 * (pool.workers - 1), f"{ev.executed} trials run after the deciding failure"


@pytest.mark.parametrize("pool", ALL, indirect=True)
@pytest.mark.parametrize("batch", [False, True])
def test_trials_run_past_the_deciding_failure_are_delivered_as_extra(pool, reference, batch):
    """With on_extra every trial that ran comes back: the decided prefix as before, the rest
    (run before the failure was known, or in its vectorised batch) as extra, each with its
    true outcome, in index order in the calling thread, after the prefix."""
    factory = ball(**{"system.settings.batch": batch})
    want = truth(PHYSICAL)
    first = want.index(False)
    calls, threads = [], set()

    def on(kind):
        return lambda i, r: (calls.append((kind, i, r.recovered)), threads.add(threading.get_ident()))

    for _ in range(2):  # the second time a BatchSystem's trials go in chunks
        calls.clear()
        ev = pool.evaluate(factory, PHYSICAL, on_result=on("result"), on_extra=on("extra"))
        assert flags(ev) == want[: first + 1] == flags(reference.evaluate(factory, PHYSICAL))
        extra = [(i, ok) for kind, i, ok in calls if kind == "extra"]
        assert calls[: first + 1] == [("result", i, want[i]) for i in range(first + 1)]
        assert calls[first + 1:] == [("extra", i, ok) for i, ok in extra]
        assert [i for i, _ in extra] == sorted(ev.extra) and all(i > first for i, _ in extra)
        assert all(ok == want[i] for i, ok in extra)
        assert ev.executed == first + 1 + len(extra), "a trial that ran is missing"
    assert threads == {threading.get_ident()}
    if batch and isinstance(pool, SerialPool):  # one vectorised call ran them all
        assert sorted(ev.extra) == list(range(first + 1, len(PHYSICAL)))


@pytest.mark.parametrize("pool", ALL, indirect=True)
def test_empty_and_malformed_batches(pool):
    factory = ball()
    ev = pool.evaluate(factory, np.zeros((0, 2)))
    assert ev.results == [] and ev.executed == 0 and not ev.cancelled
    with pytest.raises(ValueError, match=r"shape \(n, d\)"):
        pool.evaluate(factory, np.zeros(2))


@pytest.mark.parametrize("pool", ALL, indirect=True)
def test_concurrent_callers_get_their_own_results(pool):
    factory = ball(**{"system.settings.batch": False})
    out, errors = {}, []

    def goal(scale):
        try:
            out[scale] = flags(pool.evaluate(factory, PHYSICAL, parameters={"scale": scale}, stop_on_failure=False))
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=goal, args=(s,)) for s in (0.8, 1.2, 1.6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors
    assert out == {s: truth(PHYSICAL, s) for s in (0.8, 1.2, 1.6)}
    assert len(pool.worker_pids()) <= pool.workers  # never more processes than workers


@pytest.mark.parametrize("pool", PARALLEL, indirect=True)
def test_dispatch_is_fair_a_later_small_job_does_not_wait_for_a_big_one(pool):
    """Decided by the order of events, not by the clock: the small job starts once the big
    one has a result, and must be done while most of the big one is still to come (served
    first-come, it would wait for all 16 to be dispatched)."""
    fac = CallableSystemFactory(SPACE, slow_inside)
    big_done, started = [], threading.Event()

    def on_big(i, r):
        big_done.append(i)
        started.set()

    t = threading.Thread(target=pool.evaluate, args=(fac, np.zeros((16, 2))),
                         kwargs={"stop_on_failure": False, "on_result": on_big})
    t.start()
    assert started.wait(60), "the big job never produced a result"
    pool.evaluate(fac, np.zeros((2, 2)), stop_on_failure=False)
    decided_before_small = len(big_done)
    t.join(60)
    assert len(big_done) == 16
    assert decided_before_small <= 8, f"the small job waited for {decided_before_small} of the big one's 16 trials"


def test_serial_callers_take_turns_and_a_waiting_one_can_cancel(serial_pool):
    """The second caller waits for its turn while the first runs (it has a result, so it holds
    the turn); cancelled while waiting, it returns with nothing run, the first still running."""
    fac = CallableSystemFactory(SPACE, slow_inside)
    first_ran, stop_first = threading.Event(), threading.Event()
    t = threading.Thread(target=serial_pool.evaluate, args=(fac, np.zeros((200, 2))),
                         kwargs={"on_result": lambda i, r: first_ran.set(), "should_stop": stop_first})
    t.start()
    try:
        assert first_ran.wait(60), "the first caller never ran a trial"
        polls = []
        ev = serial_pool.evaluate(fac, np.zeros((2, 2)), should_stop=lambda: polls.append(1) or len(polls) > 3)
        assert ev.cancelled and ev.results == [] and ev.executed == 0
        assert t.is_alive(), "the waiting caller returned only after the first one finished"
    finally:
        stop_first.set()
        t.join(60)


@pytest.mark.parametrize("pool", PARALLEL, indirect=True)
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


# -- cancel ---------------------------------------------------------------------


@pytest.mark.parametrize("pool", ALL, indirect=True)
def test_should_stop_cancels_with_partial_results(pool):
    """Stopped once the first result is in, the call returns the results decided so far and
    does not run the rest (how promptly: bench/bench_pool.py's cancel line, not asserted)."""
    fac = CallableSystemFactory(SPACE, slow_inside)
    got = threading.Event()
    ev = pool.evaluate(fac, np.zeros((40, 2)), stop_on_failure=False, on_result=lambda i, r: got.set(),
                       should_stop=got.is_set)
    assert ev.cancelled
    assert 0 < len(ev.results) < 40 and ev.executed >= len(ev.results)
    assert ev.executed <= 20, f"{ev.executed} of 40 trials started after the stop"  # ~1 + workers
    stop = threading.Event()  # an Event works too; set before the call, nothing runs
    stop.set()
    ev = pool.evaluate(fac, np.zeros((4, 2)), should_stop=stop)
    assert ev.cancelled and ev.results == [] and ev.executed == 0
    assert flags(pool.evaluate(fac, np.zeros((2, 2)))) == [True, True]  # usable straight away


# -- faults -----------------------------------------------------------------------


@pytest.mark.parametrize("pool", ALL, indirect=True)
def test_exceptions_nan_and_invalid_results_are_failures_with_reasons(pool):
    pts = np.array([[-0.5, 0.0], [0.5, 0.0]])
    ev = pool.evaluate(CallableSystemFactory(SPACE, raises), pts, stop_on_failure=False)
    assert flags(ev) == [True, False]
    assert ev.results[1].reason.startswith("exception: RuntimeError: boom")
    assert pool.evaluate(CallableSystemFactory(SPACE, returns_nan), pts[:1]).results[0].reason == "nan"
    assert pool.evaluate(CallableSystemFactory(SPACE, returns_text), pts[:1]).results[0].reason == \
        "invalid_result: 'yes'"


@pytest.mark.parametrize("pool", PARALLEL, indirect=True)
def test_a_worker_killed_mid_trial_is_replaced_and_results_unchanged(pool):
    fac = CallableSystemFactory(SPACE, slow_inside)
    pts = np.random.default_rng(1).uniform(-1, 1, size=(12, 2))
    before = pool.replaced
    victim = pool.worker_pids()[0]
    killed = []

    def kill_once(i, r):  # mid-batch, whatever the machine's speed: after the first result
        if not killed:
            killed.append(os.kill(victim, 9))

    ev = pool.evaluate(fac, pts, stop_on_failure=False, on_result=kill_once)
    assert killed
    assert flags(ev) == [inside(p) for p in pts]
    assert ev.executed >= len(pts)
    assert pool.replaced == before + 1 and victim not in pool.worker_pids()


@pytest.mark.parametrize("pool", PARALLEL, indirect=True)
def test_a_trial_that_kills_its_worker_twice_is_worker_died(pool):
    before = pool.replaced
    ev = pool.evaluate(CallableSystemFactory(SPACE, dies_when_positive), np.array([[-0.5, 0], [0.5, 0]]),
                       stop_on_failure=False)
    assert flags(ev) == [True, False]
    assert ev.results[1].reason == "worker_died"
    assert pool.replaced == before + 2
    # the replacements work
    assert flags(pool.evaluate(CallableSystemFactory(SPACE, dies_when_positive), np.array([[-0.1, 0]]))) == [True]


@pytest.fixture
def timed_pool(request):
    """A pool with a trial_timeout: a fresh process pool (0.5 s), or the module's Ray pool."""
    if request.param == "ray":
        yield request.getfixturevalue("ray_pool"), RAY_TIMEOUT
    else:
        with ProcessPool(2, trial_timeout=0.5) as p:
            yield p, 0.5


@pytest.mark.parametrize("timed_pool", PARALLEL, indirect=True)
def test_a_hung_trial_is_killed_as_timeout_wall(timed_pool):
    pool, limit = timed_pool
    pids = pool.worker_pids()
    start = time.monotonic()
    ev = pool.evaluate(CallableSystemFactory(SPACE, hangs), np.array([[-0.5, 0], [0.5, 0]]), stop_on_failure=False)
    assert time.monotonic() - start < 25  # the hung trial sleeps 30 s: it was stopped, not waited for
    assert flags(ev) == [True, False] and ev.results[1].reason == "timeout_wall"
    killed = set(pids) - set(pool.worker_pids())
    assert len(killed) == 1 and all(gone(pid) for pid in killed)
    assert flags(pool.evaluate(CallableSystemFactory(SPACE, inside), np.zeros((2, 2)))) == [True, True]


def test_a_trial_hung_past_the_deciding_failure_does_not_hold_the_run(monkeypatch):
    """Waiting for extra trials (for the log) is bounded: without trial_timeout a trial that
    hangs past the failure is abandoned, not waited for."""
    from robustness_ros.core.evaluation import dispatcher

    monkeypatch.setattr(dispatcher, "DRAIN_MIN", 1.0)
    extra = []
    with ProcessPool(2) as p:
        start = time.monotonic()
        ev = p.evaluate(CallableSystemFactory(SPACE, fails_or_hangs), np.array([[-0.5, 0], [0.5, 0]]),
                        on_extra=lambda i, r: extra.append(i))
        assert time.monotonic() - start < 25  # the hung trial sleeps 30 s
    assert flags(ev) == [False] and extra == [] and ev.executed == 2


def test_no_worker_process_outlives_a_closed_pool():
    with ProcessPool(2, trial_timeout=0.5) as p:
        pids = p.worker_pids()
        p.evaluate(CallableSystemFactory(SPACE, hangs), np.array([[0.5, 0]]))
        pids += p.worker_pids()
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    assert not [c for c in multiprocessing.active_children() if c.name == "robustness-worker" and c.pid in pids]


# -- errors raised in the caller ------------------------------------------------------


@pytest.mark.parametrize("pool", ALL, indirect=True)
def test_a_system_that_cannot_be_built_raises_in_the_caller(pool):
    # valid on paper (options are checked when it is loaded), but it never settles within 0.05 s:
    # only building it in the worker can tell
    bad = ExperimentSystemFactory.from_experiment(load_experiment("pendulum", {"attractor.settle_time": 0.05}))
    for _ in range(2):  # and again: the worker did not keep a half-built system
        with pytest.raises(ExperimentError, match="attractor.settle_time: no fixed point"):
            pool.evaluate(bad, PHYSICAL[:2])
    assert flags(pool.evaluate(ball(), PHYSICAL[:2], stop_on_failure=False)) == truth(PHYSICAL[:2])


@pytest.mark.parametrize("pool", ALL, indirect=True)
def test_an_unpicklable_factory_is_a_clear_error_where_it_must_travel(pool):
    locked = CallableSystemFactory(SPACE, functools.partial(locked_inside, threading.Lock()))
    if isinstance(pool, SerialPool) or pool.scheduler.local:  # cheap: nothing leaves the caller, it just runs
        assert flags(pool.evaluate(locked, np.zeros((2, 2)))) == [True, True]
    else:
        with pytest.raises(PoolError, match="picklable"):
            pool.evaluate(locked, np.zeros((2, 2)))
    if isinstance(pool, ProcessPool) and not pool.scheduler.local:  # a lambda cannot travel either (Ray can)
        with pytest.raises(PoolError, match="picklable"):
            pool.evaluate(CallableSystemFactory(SPACE, lambda s: True), np.zeros((2, 2)))
    assert flags(pool.evaluate(CallableSystemFactory(SPACE, inside), np.zeros((1, 2)))) == [True]


@pytest.mark.parametrize("make", [SerialPool, lambda: ProcessPool(1)], ids=["serial", "process"])
def test_a_closed_pool_refuses_work(make):
    p = make()
    p.close()
    with pytest.raises(PoolError, match="closed"):
        p.evaluate(CallableSystemFactory(SPACE, inside), np.zeros((1, 2)))
    p.close()  # idempotent


def test_a_broken_dispatcher_fails_the_evaluation_instead_of_hanging():
    factory = CallableSystemFactory(SPACE, recovers=inside)
    factory.key = ["not", "hashable"]  # a broken factory: the dispatcher cannot index it
    with ProcessPool(1) as pool:
        with pytest.raises(PoolError, match="dispatcher failed"):
            pool.evaluate(factory, np.array([[0.1, 0.0], [0.2, 0.0]]))
        with pytest.raises(PoolError, match="dispatcher failed"):  # and the pool says so from then on
            pool.evaluate(CallableSystemFactory(SPACE, recovers=inside), np.array([[0.1, 0.0]]))
