"""ODE reference systems, compiled: each is one file with its right-hand side and failure
predicates (``@njit``); :mod:`.base` runs them through :mod:`.kernel` (RK4, the shared
recovery rule, settling), bound per system by :mod:`.compiled`.

Each class takes a validated :class:`~robustness_ros.core.model.experiment.Experiment`; the
types are named in :data:`robustness_ros.core.systems.registry.SYSTEM_TYPES`.
"""

from __future__ import annotations

from .base import OdeSystem
from .cloth import Cloth
from .ellipsoid import Ellipsoid
from .mass_spring import MassSpring
from .pendulum import ForcedPendulum, Pendulum
from .van_der_pol import VanDerPol, VanDerPolReversed

ODE_SYSTEMS: dict[str, type[OdeSystem]] = {
    cls.type_name: cls for cls in (MassSpring, Pendulum, ForcedPendulum, VanDerPol, VanDerPolReversed, Cloth,
                Ellipsoid)
}

__all__ = ["ODE_SYSTEMS", "OdeSystem", "Cloth", "Ellipsoid", "MassSpring", "Pendulum", "ForcedPendulum",
           "VanDerPol", "VanDerPolReversed"]
