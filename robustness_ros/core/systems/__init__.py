"""Reference systems and the registry that maps an experiment's ``system.type`` to a
builder ``build(experiment) -> System``.

Builders are named as ``"module:function"`` and imported on first use, so an ODE
experiment never imports pybullet.
"""

from __future__ import annotations

import importlib

from ..model.experiment import Experiment, ExperimentError
from ..model.system import System

# system.type -> "module:builder"; each builder takes a validated Experiment.
SYSTEM_TYPES: dict[str, str] = {}


def register_system(type_name: str, target: str) -> None:
    """Register a builder for ``system.type == type_name`` (``target`` is "module:function")."""
    SYSTEM_TYPES[type_name] = target


def build_system(experiment: Experiment) -> System:
    """Build the system an experiment names; unknown types name the field and the options."""
    target = SYSTEM_TYPES.get(experiment.system.type)
    if target is None and ":" in experiment.system.type:  # a system of your own: "package.module:builder"
        target = experiment.system.type
    if target is None:
        raise ExperimentError(
            f"system.type: unknown system type {experiment.system.type!r}; known: {sorted(SYSTEM_TYPES)}"
        )
    module_name, func_name = target.split(":")
    try:
        builder = getattr(importlib.import_module(module_name), func_name)
    except (ImportError, AttributeError) as exc:
        raise ExperimentError(f"system.type: cannot import {target!r}: {exc}") from None
    return builder(experiment)


# --- vectorised ODE reference systems (robustness_ros.core.systems.ode) ----------------
for _ode_type in ("mass_spring", "pendulum", "forced_pendulum", "van_der_pol", "cloth", "ellipsoid"):
    register_system(_ode_type, f"robustness_ros.core.systems.ode:build_{_ode_type}")
del _ode_type


register_system("analytic_ellipsoid", "robustness_ros.core.systems.analytic:build")

# --- pybullet systems (robustness_ros.core.systems.bullet) -----------------------------
register_system("laikago", "robustness_ros.core.systems.bullet.laikago:build")
register_system("bullet_pendulum", "robustness_ros.core.systems.bullet.pendulum:build")
