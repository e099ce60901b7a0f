"""robustness_ros: how robust is a simulated robot to disturbances, and which design is
most robust.

The public Python API (no ROS needed)::

    from robustness_ros import Dimension, DisturbanceSpace, estimate_min_radius
"""

from .core.evaluation import ProcessPool, SerialPool, make_pool
from .core.minrad.result import MinRadResult
from .core.minrad.run import estimate_min_radius, run_experiment_minrad
from .core.model.minrad_settings import STRATEGIES, MinRadSettings
from .core.model.options import RequestError
from .core.model.records import IterationRecord, TrialRecord
from .core.model.spaces import Dimension, DisturbanceSpace, Parameter, ParameterSpace, SpaceError
from .core.version import __version__

MinRadError = RequestError  # the name the Python API has always raised

__all__ = [
    "STRATEGIES",
    "Dimension",
    "DisturbanceSpace",
    "IterationRecord",
    "MinRadError",
    "MinRadResult",
    "MinRadSettings",
    "Parameter",
    "ParameterSpace",
    "ProcessPool",
    "RequestError",
    "SerialPool",
    "SpaceError",
    "TrialRecord",
    "estimate_min_radius",
    "make_pool",
    "run_experiment_minrad",
    "__version__",
]
