"""Which class simulates an experiment's ``system.type``, and the checks it makes at load.

A system type names a class (``"module:Class"``) with two class methods: ``check(experiment)``
validates everything the system reads from the experiment (its ``system.settings`` and
``failure`` options, disturbance kinds, tunable parameters, attractor type) without
simulating, and ``from_experiment(experiment)`` builds it. Classes are imported on first use,
so an ODE experiment never imports pybullet. A type of your own is its import path:
``system: {type: "my_package.my_module:MySystem"}``.
"""

from __future__ import annotations

import importlib
import logging

from .options import ExperimentError

_CORE = "robustness_ros.core.systems"
SYSTEM_TYPES: dict[str, str] = {
    "mass_spring": f"{_CORE}.ode.mass_spring:MassSpring",
    "pendulum": f"{_CORE}.ode.pendulum:Pendulum",
    "forced_pendulum": f"{_CORE}.ode.pendulum:ForcedPendulum",
    "van_der_pol": f"{_CORE}.ode.van_der_pol:VanDerPol",
    "van_der_pol_reversed": f"{_CORE}.ode.van_der_pol:VanDerPolReversed",
    "cloth": f"{_CORE}.ode.cloth:Cloth",
    "ellipsoid": f"{_CORE}.ode.ellipsoid:Ellipsoid",
    "analytic_ellipsoid": f"{_CORE}.analytic:AnalyticEllipsoid",
    "legged": f"{_CORE}.legged.engines:Legged",    # any legged robot from its URDF; engine: pybullet or mujoco
    "laikago": f"{_CORE}.legged.engines:Laikago",  # legged with the Laikago's URDF and raked pose as defaults
    "bullet_pendulum": f"{_CORE}.bullet.pendulum:BulletPendulum",
    "ros": f"{_CORE}.external:ExternalSystem",  # simulated by ROS nodes (docs/simulator_contract.md)
}


def register_system(type_name: str, target: str) -> None:
    """Name ``target`` (``"module:Class"``) as the class of ``system.type == type_name``."""
    SYSTEM_TYPES[type_name] = target


def system_class(type_name: str):
    """The class of a system type; unknown or unimportable types are an error naming ``system.type``."""
    target = SYSTEM_TYPES.get(type_name)
    if target is None and ":" in type_name:
        target = type_name
    if target is None:
        raise ExperimentError(f"system.type: unknown system type {type_name!r}; known: {sorted(SYSTEM_TYPES)} "
                              "or 'package.module:Class'")
    module_name, _, attr = target.partition(":")
    try:
        cls = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ExperimentError(f"system.type: cannot import {target!r}: {exc}") from None
    for method in ("check", "from_experiment"):
        if not callable(getattr(cls, method, None)):
            raise ExperimentError(f"system.type: {target!r} has no class method {method}(experiment)")
    return cls


def check_system(experiment) -> None:
    """Validate what the experiment's system reads from it (raises :class:`ExperimentError`)."""
    system_class(experiment.system.type).check(experiment)


def build_system(experiment):
    """Build the system an experiment names (it settles onto its attractor)."""
    return system_class(experiment.system.type).from_experiment(experiment)


def robot_description(experiment, parameters) -> str | None:
    """The URDF text (``robot_description``) of the robot an experiment simulates with the
    design ``parameters``: the optional class method ``describe(experiment, parameters)`` of
    its system; None for systems without one (the ODE and analytic systems) or whose URDF
    cannot be read (the run goes on; its log just has no robot to show)."""
    describe = getattr(system_class(experiment.system.type), "describe", None)
    if not callable(describe):
        return None
    try:
        return describe(experiment, dict(parameters))
    except Exception as exc:  # noqa: BLE001 - a viewer's nicety must not fail a run
        logging.getLogger(__name__).warning("%s: no robot_description for the log (%s)", experiment.name, exc)
        return None
