"""Evaluation pools: run batches of disturbed trials on systems, serially, in processes or
on Ray, with one contract (:mod:`.contract`) and one dispatcher (:mod:`.dispatcher`).

- :mod:`.contract`: :class:`Evaluation`, the :class:`EvaluationPool` interface, :class:`PoolError`;
- :mod:`.factories`: picklable recipes that build a system in a worker;
- :mod:`.trials`: running trials safely inside any worker;
- :mod:`.jobs`, :mod:`.scheduling`, :mod:`.dispatcher`: the dispatcher and its policy;
- :mod:`.costs`, :mod:`.local`: measured costs, and callers that run the trials workers would
  not pay for (``ProcessPool(local=True)``, what :func:`make_pool` gives a run);
- :mod:`.backend`: what a transport implements; :mod:`.serial`, :mod:`.process` and
  :mod:`.ray_backend` (imported on demand: Ray is optional) implement it;
- :mod:`.pools`: :func:`make_pool`, :func:`open_pool`, :func:`default_workers`.
"""

from .contract import Evaluation, EvaluationPool, PoolError, as_should_stop
from .factories import CallableSystem, CallableSystemFactory, ExperimentSystemFactory
from .pools import default_workers, make_pool, open_pool
from .process import ProcessPool
from .serial import SerialPool

__all__ = [
    "CallableSystem",
    "CallableSystemFactory",
    "Evaluation",
    "EvaluationPool",
    "ExperimentSystemFactory",
    "PoolError",
    "ProcessPool",
    "SerialPool",
    "as_should_stop",
    "default_workers",
    "make_pool",
    "open_pool",
]
