"""Ray backend beyond the shared contract (test_contract.py): the same minRad results as the
process pool for the same seed, concurrent minRad runs, a full instance, arguments, shutdown."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from robustness_ros.core.evaluation import ExperimentSystemFactory, ProcessPool, SerialPool, open_pool  # noqa: E402
from robustness_ros.core.evaluation.ray_backend import RayPool  # noqa: E402
from robustness_ros.core.minrad.run import MinRadRun  # noqa: E402

from .helpers import gone  # noqa: E402

pytestmark = [pytest.mark.ray, pytest.mark.timeout(120)]


@pytest.fixture(scope="module")
def ray_pool():
    with RayPool(2) as pool:
        yield pool


@pytest.fixture(scope="module")
def process_pool():
    with ProcessPool(2) as pool:
        yield pool


def minrad(pool, experiment, **request):
    return MinRadRun.from_request(experiment, log_mode="off", **request).execute(pool)


def decided(result) -> dict:
    """Everything a result says except simulations_total (wasted trials depend on timing)."""
    out = result.to_dict()
    out.pop("simulations_total")
    return out


@pytest.mark.parametrize("experiment, request_, truth", [
    ("analytic_ball", {"samples": 16, "iterations": 7, "seed": 5}, 0.4),
    ("ellipsoid", {"samples": 8, "iterations": 5, "seed": 2}, 0.5),          # shape 1: R* = min(1, 1/2)
    ("pendulum", {"samples": 6, "iterations": 4, "seed": 11}, None),
])
def test_same_seed_same_result_as_the_process_pool(ray_pool, process_pool, experiment, request_, truth):
    by_ray = minrad(ray_pool, experiment, **request_)
    by_process = minrad(process_pool, experiment, **request_)
    assert decided(by_ray) == decided(by_process)
    assert by_ray.history, "no iteration ran"
    if truth is not None:  # bisection never brackets above the truth (failures are real)
        assert by_ray.radius <= truth + 1e-12
        assert by_ray.radius_upper >= truth - 2 * by_ray.resolution


def test_concurrent_callers_each_get_their_own_correct_result(ray_pool):
    seeds = (1, 2, 3)
    want = {s: decided(minrad(SerialPool(), "analytic_ball", samples=8, iterations=6, seed=s)) for s in seeds}
    got, errors = {}, []

    def goal(seed):
        try:
            got[seed] = decided(minrad(ray_pool, "analytic_ball", samples=8, iterations=6, seed=seed))
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=goal, args=(s,)) for s in seeds]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors
    assert got == want


def test_a_second_pool_on_a_full_instance_is_a_clear_error_not_a_hang(ray_pool):
    start = time.monotonic()
    with pytest.raises(ValueError, match="backend ray: .*0 free CPUs for 1 workers"):
        open_pool("ray", 1)  # the fixture's 2 actors hold both CPUs of the local instance
    with pytest.raises(RuntimeError, match="free CPUs"):
        RayPool(1)
    assert time.monotonic() - start < 60  # a clear error, not a hang (Ray's own wait is minutes)
    assert ray.is_initialized(), "a failed second pool shut down Ray under the first"
    assert minrad(ray_pool, "analytic_ball", samples=4, iterations=3).history


def test_invalid_arguments_name_the_problem():
    with pytest.raises(ValueError, match="workers"):
        RayPool(0)
    with pytest.raises(ValueError, match="trial_timeout"):
        RayPool(1, trial_timeout=-1)
    with pytest.raises(ValueError, match="address"):
        RayPool(1, address="")
    with pytest.raises(ValueError, match="ray://.*not supported.*host:port"):
        RayPool(1, address="ray://127.0.0.1:10001")


def test_close_stops_the_actors_and_the_ray_instance_it_started(ray_pool):  # keep last: closes the fixture
    pids = ray_pool.worker_pids()
    assert all(isinstance(p, int) and p != os.getpid() for p in pids)
    ray_pool.close()
    assert not ray.is_initialized()
    assert all(gone(p) for p in pids)
    with pytest.raises(RuntimeError, match="closed"):
        ray_pool.evaluate(ExperimentSystemFactory.from_name("analytic_ball"), np.zeros((1, 2)))
    ray_pool.close()  # idempotent


def test_cli_backend_ray_gives_the_process_pool_answer():
    import json
    import subprocess
    import sys

    def cli(*flags):
        proc = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", "analytic_ball", "--samples", "8",
                               "--iterations", "5", "--seed", "9", "--workers", "2", "--json", "--quiet",
                               "--log-mode", "off", *flags], capture_output=True, text=True, timeout=90)
        assert proc.returncode == 0, proc.stderr[-2000:]
        out = json.loads(proc.stdout)
        out.pop("simulations_total")
        return out

    assert cli("--backend", "ray") == cli("--backend", "process")
