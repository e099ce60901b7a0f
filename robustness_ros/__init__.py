"""robustness_ros: how robust is a simulated robot to disturbances, and which design is
most robust.

The public Python API (no ROS needed)::

    from robustness_ros import Dimension, DisturbanceSpace, estimate_min_radius
"""

from .core.spaces import Dimension, DisturbanceSpace, Parameter, ParameterSpace, SpaceError

__version__ = "0.1.0"

__all__ = [
    "Dimension",
    "DisturbanceSpace",
    "Parameter",
    "ParameterSpace",
    "SpaceError",
    "__version__",
]
