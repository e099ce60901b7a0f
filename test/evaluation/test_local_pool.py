"""A pool whose caller runs trials too (``ProcessPool(local=True)``, what ``make_pool`` gives a
run): cheap jobs stay in the caller, workers are forked on demand and inherit the systems the
caller built, results are those of the serial pool, and what needs isolation still gets it."""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

from robustness_ros.core.evaluation import (
    CallableSystemFactory,
    ExperimentSystemFactory,
    PoolError,
    ProcessPool,
    SerialPool,
)
from robustness_ros.core.evaluation.pools import make_pool
from robustness_ros.core.minrad.run import run_experiment_minrad
from robustness_ros.core.model.experiment import load_experiment

from .helpers import SPACE, BuildPidFactory, gone, slow_dies_when_positive, slow_locked_inside

pytestmark = pytest.mark.timeout(120)
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def flags(ev):
    return [r.recovered for r in ev.results]


def decided(result) -> dict:
    out = result.to_dict()
    out.pop("simulations_total")  # discarded trials depend on timing
    return out


def test_make_pool_gives_a_run_a_local_pool_unless_it_needs_trial_timeouts():
    with make_pool(2) as p:
        assert isinstance(p, ProcessPool) and p.scheduler.local
    with make_pool(2, trial_timeout=1.0) as p:
        assert not p.scheduler.local
    with pytest.raises(ValueError, match="trial_timeout"):
        ProcessPool(2, local=True, trial_timeout=1.0)


@pytest.mark.parametrize("batch", [False, True])
def test_cheap_jobs_stay_in_the_caller_and_no_worker_is_started(batch):
    factory = ExperimentSystemFactory.from_experiment(load_experiment("analytic_ball", {"system.settings.batch": batch}))
    points = np.random.default_rng(0).uniform(-1, 1, (30, 2)) * np.array([200.0, 100.0])
    with ProcessPool(2, local=True) as pool, SerialPool() as serial:
        for _ in range(3):
            assert flags(pool.evaluate(factory, points)) == flags(serial.evaluate(factory, points))
        assert pool.worker_pids() == [] and pool.local_trials > 0


def test_forked_workers_inherit_the_systems_the_caller_built():
    with ProcessPool(2, local=True) as pool:
        ev = pool.evaluate(BuildPidFactory(), np.zeros((8, 2)), stop_on_failure=False)
        pids = set(pool.worker_pids())
    assert len(pids) == 2 and all(r.recovered for r in ev.results)
    assert {r.info["built_in"] for r in ev.results} == {os.getpid()}  # nobody built it again
    assert {r.info["pid"] for r in ev.results} & pids  # and workers ran trials


@pytest.mark.parametrize("batch", [False, True])
def test_a_minrad_run_is_the_serial_one(batch):
    exp = load_experiment("analytic_ball", {"system.settings.batch": batch, "system.settings.sleep": 0.002,
                                            "minrad.samples": 12, "minrad.iterations": 6})
    with SerialPool() as serial:
        want = decided(run_experiment_minrad(exp, serial))
    with ProcessPool(2, local=True) as pool:
        assert decided(run_experiment_minrad(exp, pool)) == want
        assert decided(run_experiment_minrad(exp, pool)) == want  # and again, on the warm pool


def test_a_trial_that_kills_its_worker_is_retried_in_a_worker_never_in_the_caller():
    factory = CallableSystemFactory(SPACE, slow_dies_when_positive)
    with ProcessPool(2, local=True) as pool:
        points = np.array([[-0.5, 0.0], [-0.4, 0.0], [0.5, 0.0], [-0.3, 0.0]])  # the first is measured here
        ev = pool.evaluate(factory, points, stop_on_failure=False)
        assert flags(ev) == [True, True, False, True] and ev.results[2].reason == "worker_died"
        assert pool.replaced == 2
        ev = pool.evaluate(factory, np.array([[0.5, 0.0]]))  # one trial, nothing else waiting: still a worker
        assert ev.results[0].reason == "worker_died"


def test_an_unpicklable_factory_is_a_clear_error_once_its_trials_must_travel():
    locked = CallableSystemFactory(SPACE, functools.partial(slow_locked_inside, threading.Lock()))
    with ProcessPool(2, local=True) as pool:
        with pytest.raises(PoolError, match="picklable"):
            pool.evaluate(locked, np.zeros((4, 2)))  # the first trial is measured here, the rest must travel


SCRIPT = textwrap.dedent("""
    import sys, numpy as np
    from robustness_ros.core.evaluation import CallableSystemFactory, ProcessPool
    from test.evaluation.helpers import SPACE, slow_inside

    if __name__ == "__main__":
        with ProcessPool(2, local=True) as pool:
            pool.evaluate(CallableSystemFactory(SPACE, slow_inside), np.zeros((4, 2)), stop_on_failure=False)
            print(*pool.worker_pids(), flush=True)
            pool.evaluate(CallableSystemFactory(SPACE, slow_inside), np.zeros((400, 2)), stop_on_failure=False)
""")


def test_forked_workers_exit_when_their_caller_is_killed():
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert len(pids) == 2
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        assert all(gone(pid) for pid in pids)
    finally:
        if proc.poll() is None:
            proc.kill()
