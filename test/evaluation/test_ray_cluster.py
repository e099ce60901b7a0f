"""Joining an existing Ray cluster: a head started with ``ray start`` (loopback only, token
authentication as Ray 2.60 does by default) and the CLI as a separate driver given its
address; the answer equals the process pool's."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

pytestmark = [pytest.mark.ray, pytest.mark.timeout(180)]

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def answers(port: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
            return True
        except OSError:
            time.sleep(0.2)
    return False


@pytest.fixture(scope="module")
def cluster():
    """A one-node cluster: `ray start --head --block` (SIGTERM stops it and its processes)."""
    port = free_port()
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="token", RAY_AUTH_TOKEN=secrets.token_hex(16),
               RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0")  # keeps 127.0.0.1 (else Ray advertises the host's address)
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths live under it
    log = Path(temp) / "head.log"  # a file, not a pipe nobody reads while the head runs
    with log.open("w") as out:
        head = subprocess.Popen([str(Path(sys.executable).with_name("ray")), "start", "--head", "--block",
                                 "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
                                 "--include-dashboard=false", f"--temp-dir={temp}"],
                                env=env, stdout=out, stderr=subprocess.STDOUT)
    try:
        if not answers(port, 90.0):
            head.terminate()
            head.wait(timeout=30)
            pytest.fail(f"ray head did not start: {log.read_text()[-2000:]}")
        yield f"127.0.0.1:{port}", env
    finally:
        head.terminate()
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()
        shutil.rmtree(temp, ignore_errors=True)


def minrad_cli(env, *flags) -> dict:
    proc = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", "analytic_ball", "--samples", "8",
                           "--iterations", "5", "--seed", "9", "--workers", "2", "--json", "--quiet",
                           "--log-mode", "off", *flags], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout)
    out.pop("simulations_total")  # trials started but not needed depend on timing
    return out


def test_the_cli_joins_a_running_cluster_and_answers_like_the_process_pool(cluster):
    address, env = cluster
    joined = minrad_cli(env, "--backend", "ray", "--ray-address", address)
    assert joined == minrad_cli(env, "--backend", "process")
    assert joined["radius"] <= 0.4 <= joined["radius_upper"]  # analytic_ball: R* = 0.4 exactly


def test_a_driver_with_a_wrong_token_is_refused_with_the_address_named(cluster):
    address, env = cluster
    env = dict(env, RAY_AUTH_TOKEN=secrets.token_hex(16))
    proc = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", "analytic_ball", "--samples", "4",
                           "--iterations", "2", "--quiet", "--log-mode", "off", "--backend", "ray",
                           "--ray-address", address], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert "cannot start or join Ray" in last and address.split(":")[1] in last, proc.stderr[-2000:]
