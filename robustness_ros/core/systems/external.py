"""``system.type: ros``: a system simulated outside this process, by simulator nodes that
answer the ``evaluate`` service (docs/simulator_contract.md).

The experiment still says everything the measurement needs: the disturbance space D (names,
bounds, units: the node receives physical values by dimension name), the attractor check's
settings, the minRad defaults. ``system.settings.simulators`` may name the nodes (e.g.
``[/pendulum_sim]``); a goal or the server's parameter ``simulators`` overrides it. Nothing
here imports ROS: the nodes layer's ``ros`` evaluation backend sends the trials, and building
the system in this process is an error that says so.
"""

from __future__ import annotations

from ..model.experiment import Experiment, ExperimentError
from ..model.options import reject_unknown

TYPE_NAME = "ros"


def simulator_names(experiment: Experiment) -> list[str]:
    """The simulator nodes ``system.settings.simulators`` names (``[]``: none given)."""
    names = experiment.system.settings.get("simulators", [])
    if not isinstance(names, list) or not all(isinstance(n, str) and n.strip() for n in names):
        raise ExperimentError(f"system.settings.simulators: expected a list of node names such as "
                              f"['/pendulum_sim'], got {names!r}")
    return [n.strip() for n in names]


class ExternalSystem:
    """The experiment of a system that runs in simulator nodes (see the module docstring)."""

    @classmethod
    def check(cls, experiment: Experiment) -> None:
        reject_unknown(experiment.system.settings, {"simulators"}, "system.settings")
        simulator_names(experiment)
        if experiment.parameters.parameters:
            raise ExperimentError("parameters: a system of type ros keeps its design in its simulator nodes; "
                                  "remove the parameters section (set the nodes' own parameters instead)")

    @classmethod
    def from_experiment(cls, experiment: Experiment):
        raise ExperimentError(f"system.type: experiment {experiment.name!r} is simulated by ROS simulator nodes "
                              "(type ros): measure it with the ros backend (the MinRad goal's simulators or "
                              "backend field, or minrad_server's parameter simulators)")
