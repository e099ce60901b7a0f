"""Vectorised ODE reference systems (numpy, fixed-step RK4 over a batch of trials).

Each builder takes a validated :class:`~robustness_ros.core.experiment.Experiment`; the
types are registered in :mod:`robustness_ros.core.systems`.
"""

from __future__ import annotations

from .base import Field, OdeSystem
from .cloth import Cloth
from .ellipsoid import Ellipsoid
from .mass_spring import MassSpring
from .pendulum import ForcedPendulum, Pendulum
from .van_der_pol import VanDerPol

ODE_SYSTEMS: dict[str, type[OdeSystem]] = {
    cls.type_name: cls for cls in (MassSpring, Pendulum, ForcedPendulum, VanDerPol, Cloth, Ellipsoid)
}


def build_mass_spring(experiment):
    return MassSpring(experiment)


def build_pendulum(experiment):
    return Pendulum(experiment)


def build_forced_pendulum(experiment):
    return ForcedPendulum(experiment)


def build_van_der_pol(experiment):
    return VanDerPol(experiment)


def build_cloth(experiment):
    return Cloth(experiment)


def build_ellipsoid(experiment):
    return Ellipsoid(experiment)


__all__ = ["ODE_SYSTEMS", "Field", "OdeSystem", "Cloth", "Ellipsoid", "MassSpring", "Pendulum", "ForcedPendulum",
           "VanDerPol", "build_mass_spring", "build_pendulum", "build_forced_pendulum", "build_van_der_pol",
           "build_cloth", "build_ellipsoid"]
