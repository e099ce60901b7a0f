"""Which class simulates an experiment's ``system.type``: the systems of this package, by name.

A system type names a class with the class methods of the system protocol
(:class:`~robustness_ros.core.model.system.SystemType`): ``check(experiment)`` validates
everything the system reads from the experiment (its ``system.settings`` and ``failure``
options, disturbance kinds, tunable parameters, attractor type) without simulating, and
``from_experiment(experiment)`` builds it. The built-in classes live beside this module and
are imported on first use, so an ODE experiment never imports pybullet. A type of your own is
its import path: ``system: {type: "my_package.my_module:MySystem"}``; :func:`register_system`
names one.

Every run checks its experiment's system here before anything is simulated
(:func:`check_system`, called when a run's system factory is made), so a bad option is refused
with its field named, in the caller, never in a worker.
"""

from __future__ import annotations

import importlib
import logging
from pathlib import Path

from ..model.options import ExperimentError

SYSTEM_TYPES: dict[str, str] = {  # type -> "module:Class", modules relative to this package
    "mass_spring": ".ode.mass_spring:MassSpring",
    "pendulum": ".ode.pendulum:Pendulum",
    "forced_pendulum": ".ode.pendulum:ForcedPendulum",
    "van_der_pol": ".ode.van_der_pol:VanDerPol",
    "van_der_pol_reversed": ".ode.van_der_pol:VanDerPolReversed",
    "cloth": ".ode.cloth:Cloth",
    "ellipsoid": ".ode.ellipsoid:Ellipsoid",
    "analytic_ellipsoid": ".analytic:AnalyticEllipsoid",
    "laikago": ".legged.engines:Laikago",  # system.settings.engine: pybullet or mujoco
    "bullet_pendulum": ".bullet.pendulum:BulletPendulum",
    "ros": ".external:ExternalSystem",  # simulated by ROS nodes (docs/simulator_contract.md)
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
        cls = getattr(importlib.import_module(module_name, __package__), attr)
    except (ImportError, AttributeError, TypeError) as exc:
        raise ExperimentError(f"system.type: cannot import {target!r}: {exc}") from None
    for method in ("check", "from_experiment"):
        if not callable(getattr(cls, method, None)):
            raise ExperimentError(f"system.type: {target!r} has no class method {method}(experiment)")
    return cls


def check_system(experiment) -> None:
    """Validate what the experiment's system reads from it (raises :class:`ExperimentError`
    naming the field, and the file as loading does)."""
    try:
        system_class(experiment.system.type).check(experiment)
    except ExperimentError as exc:
        if not experiment.source:
            raise
        raise ExperimentError(f"{Path(experiment.source).name}: {exc}") from None


def build_system(experiment):
    """Build the system an experiment names (it settles onto its attractor; building validates)."""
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
