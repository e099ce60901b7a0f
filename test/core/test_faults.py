"""Faults during a minRad run, caused for real: a worker SIGKILLed mid-trial, trials that
hang, return NaN or infinity, raise, overflow or kill their own process. Each becomes a
failed trial with its reason (or a retried trial), and the run's result is the one of an
undisturbed run / of the same experiment where those trials simply fail."""

from __future__ import annotations

import os
import signal

import pytest

from robustness_ros.core.evaluation import ProcessPool, SerialPool
from robustness_ros.core.minrad.run import MinRadRun

from ..faults import FAULT_FROM, write_faulty

pytestmark = pytest.mark.timeout(120)
TIMEOUT = 1.0  # s, per-trial wall-clock limit of the pools under test


@pytest.fixture(scope="module")
def ray_pool():
    pytest.importorskip("ray")
    from robustness_ros.core.evaluation.ray_backend import RayPool

    with RayPool(2, trial_timeout=TIMEOUT) as pool:
        yield pool


@pytest.fixture
def pool(request):
    if request.param == "ray":
        yield request.getfixturevalue("ray_pool")
    else:
        with ProcessPool(2, trial_timeout=TIMEOUT) as p:
            yield p


BACKENDS = [pytest.param("process"), pytest.param("ray", marks=pytest.mark.ray)]


def decided(result) -> dict:
    out = result.to_dict()
    out.pop("simulations_total")  # wasted (discarded) trials depend on timing
    return out


def run(pool, experiment, overrides=None, then=None, **request):
    """minRad through ``pool``; returns the result and every decided trial's reason
    (``then(record)`` is called after each decided trial)."""
    reasons = []
    from robustness_ros.core.model.experiment import load_experiment

    exp = load_experiment(experiment, overrides)
    result = MinRadRun.from_request(exp, log_mode="off", **request).execute(
        pool, on_trial=lambda rec: (reasons.append(rec.result.reason), then and then(rec)))
    return result, reasons


@pytest.mark.parametrize("pool", BACKENDS, indirect=True)
def test_worker_sigkilled_mid_trial_is_replaced_and_the_result_is_unchanged(pool):
    slow = {"system.settings.batch": False, "system.settings.sleep": 0.05}
    request = {"samples": 8, "iterations": 5, "seed": 7}
    with SerialPool() as serial:
        reference, _ = run(serial, "analytic_ball", slow, **request)
    victim = pool.worker_pids()[0]
    before = pool.replaced
    fired = []

    def kill_after_the_fifth(rec):  # during the run whatever the machine's speed
        if len(fired) == 0 and rec.trial_id >= 5:
            fired.append(os.kill(victim, signal.SIGKILL))

    result, _ = run(pool, "analytic_ball", slow, then=kill_after_the_fifth, **request)
    assert fired, "the run ended before its fifth trial"
    assert pool.replaced == before + 1
    assert victim not in pool.worker_pids()
    assert decided(result) == decided(reference)
    assert result.simulations_total >= result.simulations  # the killed trial ran again


EXPECTED_REASON = {
    "nan": "nan",
    "inf": "invalid_result: inf",
    "raise": "exception: RuntimeError: injected fault",
    "blowup": "exception: FloatingPointError: overflow",
    "kill": "worker_died",
    "segfault": "worker_died",
    "hang": "timeout_wall",
}


@pytest.mark.parametrize("pool, fault", [
    ("process", "nan"), ("process", "inf"), ("process", "raise"), ("process", "blowup"),
    ("process", "kill"), ("process", "segfault"), ("process", "hang"),
    pytest.param("ray", "raise", marks=pytest.mark.ray), pytest.param("ray", "kill", marks=pytest.mark.ray),
    pytest.param("ray", "hang", marks=pytest.mark.ray),
], indirect=["pool"])
def test_a_fault_is_a_failure_with_its_reason_and_the_result_is_the_reference(pool, fault, tmp_path):
    request = {"samples": 4, "iterations": 4, "seed": 3}
    with SerialPool() as serial:
        reference, ref_reasons = run(serial, str(write_faulty(tmp_path, "fail")), **request)
    assert "injected_fault" in ref_reasons
    result, reasons = run(pool, str(write_faulty(tmp_path, fault)), **request)  # a hang is pytest-timeout's
    failures = [r for r in reasons if r]
    assert failures and all(r.startswith(EXPECTED_REASON[fault]) for r in failures), failures
    assert decided(result) == decided(reference)
    # ground truth: trials fail exactly from |u| = FAULT_FROM on (the ellipsoid's R* is 0.4)
    assert result.radius < FAULT_FROM <= result.radius_upper
    # the pool is healthy afterwards
    fine, _ = run(pool, "analytic_ball", samples=4, iterations=2)
    assert fine.history


def test_faults_in_the_serial_pool_are_failures_too(tmp_path):
    with SerialPool() as serial:
        for fault in ("nan", "inf", "raise", "blowup"):
            result, reasons = run(serial, str(write_faulty(tmp_path, fault)), samples=4, iterations=3, seed=1)
            assert [r for r in reasons if r] and all(r.startswith(EXPECTED_REASON[fault]) for r in reasons if r)
            assert result.radius < FAULT_FROM <= result.radius_upper
