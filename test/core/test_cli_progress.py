"""Progress with an estimate of the time left: the estimate from weighted work (a fake
clock), and `robustness variance` / `optimize` printing it when stderr is not a terminal."""

from __future__ import annotations

import io
import os
import subprocess
import sys

import pytest

from robustness_ros.cli.progress import Progress


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_the_estimate_is_the_work_left_at_the_rate_so_far():
    clock, out = Clock(), io.StringIO()  # not a terminal: lines, no bar
    p = Progress(120, "variance pendulum", unit="samples", interval=5.0, stream=out, clock=clock)
    assert p.eta() is None
    clock.now += 2.0
    p.update(4)               # a run of 4 samples took 2 s
    assert out.getvalue() == ""  # before the first interval: quiet
    clock.now += 4.0
    p.update(8)               # one of 8 took 4 s: 0.5 s per sample
    assert p.eta() == pytest.approx(0.5 * (120 - 12))
    assert out.getvalue() == "variance pendulum: 12/120 samples, 6.0 s elapsed, ETA 54.0 s\n"
    clock.now += 1.0
    p.update(4)               # within the interval: no new line
    assert out.getvalue().count("\n") == 1
    assert Progress(None, "minRad", stream=io.StringIO()).eta() is None


@pytest.mark.parametrize("command", [
    ["variance", "ellipsoid", "--samples", "4,8", "--repeats", "3", "--iterations", "4"],
    ["optimize", "ellipsoid", "--method", "cmaes", "--budget", "12", "--popsize", "4", "--samples", "4",
     "--iterations", "3", "--generations", "2", "--log-mode", "off"],
])
def test_long_commands_print_their_estimate_when_not_on_a_terminal(command, tmp_path):
    env = dict(os.environ, ROBUSTNESS_PROGRESS_INTERVAL="0")
    if command[0] == "optimize":
        command = [*command, "--out", str(tmp_path / "run")]
    out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", *command], capture_output=True, text=True,
                         timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines and all(line.startswith(f"{command[0]} ellipsoid") and ", ETA " in line for line in lines), \
        out.stderr
    done, total = (float(v) for v in lines[-1].split(": ")[1].split()[0].split("/"))
    if command[0] == "optimize":  # 2 generations of 4, fewer than the budget of 12
        assert (done, total) == (8, 8) and " eval, " in lines[-1] and "ETA 0.0 s" in lines[-1]
    else:  # simulations, the total at first the runs' caps (2 n_s n_i each), then what the groups took
        totals = [float(line.split("/")[1].split()[0]) for line in lines]
        assert totals[0] == 3 * 2 * (4 + 8) * 4 and " sim, " in lines[-1]
        assert len(set(totals)) >= 2  # refined when the runs of n_s = 4 were done
        assert done == total and "ETA 0.0 s" in lines[-1], lines
