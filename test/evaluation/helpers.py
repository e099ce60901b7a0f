"""Shared by the pool tests: module-level trial functions and systems (workers import them
by name) and a check that a worker process is gone."""

from __future__ import annotations

import os
import signal
import time

import numpy as np

from robustness_ros.core.model.spaces import Dimension, DisturbanceSpace
from robustness_ros.core.model.system import TrialResult

SPACE = DisturbanceSpace([Dimension("a", -1.0, 1.0), Dimension("b", -1.0, 1.0)])


def slow_inside(s):
    time.sleep(0.15)
    return bool(np.sum(s ** 2) <= 0.5)


def inside(s):
    return bool(np.sum(s ** 2) <= 0.5)


def locked_inside(lock, s):
    """Holds a lock (through functools.partial): nothing can pickle it."""
    with lock:
        return inside(s)


def slow_locked_inside(lock, s):
    time.sleep(0.05)  # costly: a pool whose caller runs cheap trials must send it to workers
    return locked_inside(lock, s)


def raises(s):
    if s[0] > 0:
        raise RuntimeError("boom at a > 0")
    return True


def returns_nan(s):
    return float("nan")


def returns_text(s):
    return "yes"


def dies_when_positive(s):
    if s[0] > 0:
        os.kill(os.getpid(), signal.SIGKILL)
        time.sleep(1.0)  # the signal is asynchronous: do not return before it lands
    return True


def slow_dies_when_positive(s):
    time.sleep(0.05)  # costly enough that a pool whose caller runs cheap trials sends it to workers
    return dies_when_positive(s)


def hangs(s):
    time.sleep(30 if s[0] > 0 else 0)
    return True


def fails_or_hangs(s):
    """Fails at once for s_0 < 0, hangs 30 s (then recovers) for s_0 > 0."""
    time.sleep(30 if s[0] > 0 else 0)
    return s[0] > 0


class CountingSystem:
    """Counts set_parameters calls (a re-settle in a real system) and reports them per trial."""

    space = SPACE

    def __init__(self):
        self.calls = 0

    def set_parameters(self, values):
        self.calls += 1

    def run_trial(self, disturbance, record=False):
        time.sleep(0.02)
        return TrialResult(True, info={"calls": self.calls, "pid": os.getpid()})


class CountingFactory:
    key = ("test", "counting")

    def __call__(self):
        return CountingSystem()


def gone(pid: int, timeout: float = 10.0) -> bool:
    """The process has exited within ``timeout`` s (a zombie nobody reaped yet counts)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().rsplit(")", 1)[1].split()[0] == "Z":
                    return True
        except OSError:
            return True
        time.sleep(0.1)
    return False


class BuildPidSystem:
    """Reports the process that built it and the one that ran the trial (fork inheritance)."""

    space = SPACE

    def __init__(self):
        self.built_in = os.getpid()

    def set_parameters(self, values):
        pass

    def run_trial(self, disturbance, record=False):
        time.sleep(0.02)
        return TrialResult(True, info={"built_in": self.built_in, "pid": os.getpid()})


class BuildPidFactory:
    key = ("test", "build-pid")

    def __call__(self):
        return BuildPidSystem()
