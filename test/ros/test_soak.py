"""The bounded variant of bench/soak_minrad_server.py: 3 rounds of 8 concurrent goals over
loopback DDS, every answer equal to the core's, no worker leaked or replaced, flat RSS."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .nodes import ROOT

pytestmark = [pytest.mark.ros, pytest.mark.timeout(330)]


def test_soak_quick_every_goal_right_workers_constant_memory_flat():
    # generous time (a busy machine runs the rounds slower); the bench reports the wall times
    out = subprocess.run([sys.executable, str(ROOT / "bench" / "soak_minrad_server.py"), "--quick", "--json",
                          "--max-time", "280"], cwd=ROOT, capture_output=True, text=True, timeout=320)
    report = json.loads(out.stdout)
    assert len(report["rounds"]) == 3, out.stderr[-2000:]
    for row in report["rounds"]:
        assert row["correct"] == row["goals"] == 8, row
        assert row["worker_count"] == 2, row
    assert report["workers_constant"], "worker processes were replaced or leaked"
    assert report["rss_growth_mb"] < 25, report["rss_growth_mb"]
    assert report["server_exit"] == 0 and not report["traceback_in_server_log"]
    assert out.returncode == 0 and report["ok"]
