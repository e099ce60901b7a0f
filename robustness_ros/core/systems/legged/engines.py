"""``system.type: laikago`` on the engine ``system.settings.engine`` names: ``pybullet`` (the
default, :class:`~robustness_ros.core.systems.bullet.laikago.LaikagoSystem`) or ``mujoco``
(:class:`~robustness_ros.core.systems.mujoco.laikago.MujocoLaikago`). The engine's module is
imported only when an experiment uses it.
"""

from __future__ import annotations

import importlib

from ...model.experiment import Experiment
from ...model.options import check_value
from .spec import ENGINES, SETTINGS

ENGINE_CLASSES = {
    "pybullet": "robustness_ros.core.systems.bullet.laikago:LaikagoSystem",
    "mujoco": "robustness_ros.core.systems.mujoco.laikago:MujocoLaikago",
}


def engine_of(experiment: Experiment) -> str:
    """The engine an experiment names (checked: an error names ``system.settings.engine``)."""
    settings = experiment.system.settings or {}
    engine = settings.get("engine")
    if engine is None:
        return SETTINGS["engine"].default
    return check_value(engine, "system.settings.engine", str, choices=ENGINES)


class Laikago:
    """The registry's class of ``system.type: laikago``: each call goes to the engine's class."""

    @staticmethod
    def engine_class(experiment: Experiment):
        module, _, name = ENGINE_CLASSES[engine_of(experiment)].partition(":")
        return getattr(importlib.import_module(module), name)

    @classmethod
    def check(cls, experiment: Experiment):
        return cls.engine_class(experiment).check(experiment)

    @classmethod
    def from_experiment(cls, experiment: Experiment):
        return cls.engine_class(experiment).from_experiment(experiment)

    @classmethod
    def describe(cls, experiment: Experiment, parameters) -> str:
        return cls.engine_class(experiment).describe(experiment, parameters)
