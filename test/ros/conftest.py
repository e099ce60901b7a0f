"""Fixtures for tests that talk to real rclpy nodes over DDS."""

import pytest

rclpy = pytest.importorskip("rclpy")


@pytest.fixture
def ros_context():
    """A fresh, initialised rclpy context for one test, shut down afterwards."""
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


def spin_until(executor, predicate, timeout=10.0):
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` seconds pass."""
    import time

    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True
