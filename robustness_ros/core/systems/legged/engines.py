"""``system.type: legged`` (and its Laikago preset ``laikago``) on the engine
``system.settings.engine`` names: ``pybullet`` (the default,
:class:`~robustness_ros.core.systems.bullet.legged.BulletLegged`) or ``mujoco``
(:class:`~robustness_ros.core.systems.mujoco.legged.MujocoLegged`). The engine's module is
imported only when an experiment uses it; a preset is the engine's class with the preset's
settings defaults.
"""

from __future__ import annotations

import functools
import importlib

from ...model.experiment import Experiment
from ...model.options import check_value
from .spec import ENGINES, PRESETS, SETTINGS

ENGINE_CLASSES = {
    "pybullet": "robustness_ros.core.systems.bullet.legged:BulletLegged",
    "mujoco": "robustness_ros.core.systems.mujoco.legged:MujocoLegged",
}


def engine_of(experiment: Experiment) -> str:
    """The engine an experiment names (checked: an error names ``system.settings.engine``)."""
    settings = experiment.system.settings or {}
    engine = settings.get("engine")
    if engine is None:
        return SETTINGS["engine"].default
    return check_value(engine, "system.settings.engine", str, choices=ENGINES)


@functools.cache
def engine_class(engine: str, type_name: str = "legged"):
    """The class that simulates ``type_name`` (a key of :data:`~.spec.PRESETS`) on ``engine``."""
    module, _, name = ENGINE_CLASSES[engine].partition(":")
    base = getattr(importlib.import_module(module), name)
    if type_name == base.type_name:
        return base
    return type(f"{name}_{type_name}", (base,), {"type_name": type_name, "preset": PRESETS[type_name]})


class Legged:
    """The registry's class of ``system.type: legged``: each call goes to the engine's class."""

    type_name = "legged"

    @classmethod
    def engine_class(cls, experiment: Experiment):
        return engine_class(engine_of(experiment), cls.type_name)

    @classmethod
    def check(cls, experiment: Experiment):
        return cls.engine_class(experiment).check(experiment)

    @classmethod
    def from_experiment(cls, experiment: Experiment):
        return cls.engine_class(experiment).from_experiment(experiment)

    @classmethod
    def describe(cls, experiment: Experiment, parameters) -> str:
        return cls.engine_class(experiment).describe(experiment, parameters)


class Laikago(Legged):
    """``system.type: laikago``: ``legged`` with the Laikago's URDF and raked pose as defaults."""

    type_name = "laikago"
