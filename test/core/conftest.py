"""Fixtures the core tests share."""

import pytest

from robustness_ros.core.evaluation import SerialPool


@pytest.fixture(scope="module")
def pool():
    """One serial pool per test module (a module that needs another pool defines its own)."""
    with SerialPool() as p:
        yield p
