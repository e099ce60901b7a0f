"""A failure inside the process pool's dispatcher becomes an error for every waiting caller,
never a caller that waits forever."""

import numpy as np
import pytest

from robustness_ros.core.evaluation import CallableSystemFactory, PoolError, ProcessPool
from robustness_ros.core.model.spaces import Dimension, DisturbanceSpace

SPACE = DisturbanceSpace([Dimension("a", -1.0, 1.0)])


def inside(s):
    return bool(abs(s[0]) < 0.5)


@pytest.mark.timeout(60)
def test_broken_dispatcher_fails_the_evaluation_instead_of_hanging():
    factory = CallableSystemFactory(SPACE, recovers=inside)
    factory.key = ["not", "hashable"]  # a broken factory: the dispatcher cannot index it
    with ProcessPool(1) as pool:
        with pytest.raises(PoolError, match="dispatcher failed"):
            pool.evaluate(factory, np.array([[0.1], [0.2]]))
        with pytest.raises(PoolError, match="dispatcher failed"):  # and the pool says so from then on
            pool.evaluate(CallableSystemFactory(SPACE, recovers=inside), np.array([[0.1]]))
