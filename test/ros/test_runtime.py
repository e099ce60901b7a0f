"""run_node's shutdown on Ctrl-C: one SIGINT asks the node to stop (its request_stop, called
even while a callback holds the main thread) without a KeyboardInterrupt landing in whatever
Python code the main thread runs (a callback, a destructor, the shutdown sequence), so nothing
but the node's own log reaches stderr and the process exits 0."""

from __future__ import annotations

import signal
import sys

import pytest

from .nodes import signal_once_up

pytestmark = pytest.mark.ros

# a node whose timer callback keeps the main thread in Python code until the context is shut down
BUSY_NODE = """
import sys, time
import rclpy
from rclpy.node import Node
from robustness_ros.nodes.runtime import run_node

class Busy(Node):
    def __init__(self):
        super().__init__("busy_callback")
        self.stopping = False
        self.timer = self.create_timer(0.01, self.work)

    def request_stop(self):
        self.stopping = True

    def work(self):
        self.timer.cancel()
        print("in callback", file=sys.stderr, flush=True)
        try:
            while self.context.ok() and not self.stopping:
                time.sleep(0.01)
        except KeyboardInterrupt:
            print("KeyboardInterrupt raised in a callback", file=sys.stderr, flush=True)
            raise

raise SystemExit(run_node(Busy, threads=1))
"""


def test_one_sigint_shuts_down_without_raising_in_running_python_code():
    code, err = signal_once_up([sys.executable, "-c", BUSY_NODE], "in callback", signal.SIGINT, timeout=30)
    assert code == 0
    assert "KeyboardInterrupt" not in err and "Traceback" not in err, err
