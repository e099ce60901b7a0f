"""Where a ros-backend pool's simulators come from: running nodes named by their namespace or
their node name (:class:`ExternalSimulators`, found in the graph by :func:`find_evaluate`)
or ``simulator_node`` processes spawned for one goal (:class:`SpawnedSimulators`; each exits
when our end of its stdin closes, so none outlives a killed server), and which of them a goal
gets (:func:`goal_simulators`).

A running simulator is named either way: by the namespace its ``evaluate`` service is in
(``/sim_a`` for ``/sim_a/evaluate``: simulator_node started with ``__ns:=/sim_a``) or by its
node's full name (``/simulator_node``, ``/pendulum_sim``, ``/sim_a/simulator_node``: the node's
one service of type Evaluate, wherever it is)."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence

STOP_TIMEOUT = 10.0     # s a stopped simulator gets to exit cleanly before SIGKILL
EVALUATE_TYPE = "robustness_interfaces/srv/Evaluate"


def service_name(simulator: str) -> str:
    """The ``evaluate`` service of a simulator named by its namespace (``/sim_a`` -> ``/sim_a/evaluate``)."""
    name = simulator.strip()
    if not name.startswith("/"):
        name = "/" + name
    return name.rstrip("/") + "/evaluate"


def _full_name(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def evaluate_services(node) -> dict[str, list[str]]:
    """Every service of type Evaluate offered in ``node``'s graph -> the full names of the nodes offering it."""
    services: dict[str, list[str]] = {}
    for name, namespace in node.get_node_names_and_namespaces():
        try:
            offered = node.get_service_names_and_types_by_node(name, namespace)
        except Exception:  # the node left between the two queries
            continue
        for service, types in offered:
            if EVALUATE_TYPE in types:
                services.setdefault(service, []).append(_full_name(namespace, name))
    return services  # (not get_service_names_and_types(): it lists the services clients wait for too)


def find_evaluate(services: dict[str, list[str]], simulator: str) -> str | None:
    """The Evaluate service of ``simulator`` among ``services`` (one look at the graph, from
    :func:`evaluate_services`); None when it is not among them."""
    by_namespace = service_name(simulator)
    if by_namespace in services:
        return by_namespace
    wanted = by_namespace[: -len("/evaluate")] or "/"
    of_node = sorted(s for s, nodes in services.items() if wanted in nodes)
    if len(of_node) > 1:  # several: the one called evaluate, if any
        of_node = [s for s in of_node if s.endswith("/evaluate")] or of_node
    return of_node[0] if of_node else None


def describe_services(services: dict[str, list[str]]) -> str:
    """The Evaluate services found, for a message: ``/evaluate (node /simulator_node), ...``."""
    if not services:
        return "no Evaluate service is in the graph"
    return "Evaluate services in the graph: " + ", ".join(
        f"{s} (node {', '.join(n)})" for s, n in sorted(services.items()))


def check_simulator_names(names: Sequence[str], field_name: str) -> list[str]:
    """Distinct, non-empty simulator names; a ValueError naming ``field_name`` otherwise."""
    out = [str(n).strip() for n in names]
    if any(not n or any(c.isspace() for c in n) for n in out):
        raise ValueError(f"{field_name}: simulator names must be non-empty node namespaces such as /sim_a, "
                         f"got {list(names)!r}")
    if len(set(map(service_name, out))) != len(out):
        raise ValueError(f"{field_name}: a simulator is named twice in {out}")
    return out


class ExternalSimulators:
    """Running nodes, by name: a slot whose node died or stopped answering is set aside for
    the rest of the pool's life (someone else owns it; it cannot be restarted here)."""

    replaceable = False

    def __init__(self, names: Sequence[str]):
        self.names = list(names)
        self.size = len(self.names)

    def start(self, slot: int, generation: int) -> tuple[str, subprocess.Popen | None]:
        return self.names[slot], None

    def stop(self, processes) -> None:
        pass


class SpawnedSimulators:
    """``count`` ``simulator_node`` processes of one experiment with the design ``parameters``,
    each in a namespace of its own (unique per server, pool, slot and restart), in this
    process's ROS domain; their log goes to our stderr."""

    replaceable = True
    _pools = itertools.count()

    def __init__(self, experiment: str, count: int, parameters: Mapping[str, float] | None = None,
                 prefix: str | None = None):
        self.experiment = experiment
        self.parameters = dict(parameters or {})
        self.size = count
        self.prefix = prefix or f"/minrad_sim_{os.getpid()}_{next(self._pools)}"

    def command(self, name: str) -> list[str]:
        args = [sys.executable, "-m", "robustness_ros.nodes.simulator_node", "--ros-args", "-r", f"__ns:={name}",
                "-p", f"experiment:={self.experiment}", "-p", "rate:=1.0", "-p", "exit_with_stdin:=true"]
        for key, value in sorted(self.parameters.items()):
            args += ["-p", f"design.{key}:={float(value)!r}"]
        return args

    def start(self, slot: int, generation: int) -> tuple[str, subprocess.Popen]:
        name = f"{self.prefix}_{slot}_{generation}"
        proc = subprocess.Popen(self.command(name), stdin=subprocess.PIPE, stdout=sys.stderr.fileno(),
                                env=dict(os.environ))
        return name, proc

    def stop(self, processes: Sequence[subprocess.Popen]) -> None:
        """Ask each to stop (stdin closed, SIGTERM), wait for all, then SIGKILL what is left."""
        for proc in processes:
            close_stdin(proc)
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + STOP_TIMEOUT
        for proc in processes:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def close_stdin(proc: subprocess.Popen) -> None:
    """Close our end of a spawned simulator's stdin (it exits when it sees EOF)."""
    try:
        if proc.stdin is not None:
            proc.stdin.close()
    except OSError:
        pass


def goal_simulators(experiment, parameters: Mapping[str, float], *, backend: str = "",
                    simulators: Sequence[str] = (), server_backend: str = "process",
                    server_simulators: Sequence[str] = (), workers: int = 1, design_given: bool = False):
    """Where a goal's trials run (an experiment of ``system.type: ros`` implies the ros
    backend): ``None`` (the server's shared pool), running nodes
    (:class:`ExternalSimulators`: the goal's ``simulators``, else the server's, else the
    experiment's ``system.settings.simulators``) or ``workers`` spawned ``simulator_node``
    processes of the experiment with the goal's design. An impossible choice is a RequestError naming the goal field."""
    from ..core.model.options import RequestError
    from ..core.systems.external import TYPE_NAME

    if backend not in ("", "ros", server_backend):
        raise RequestError("backend", f"{backend!r}: a goal may ask for '' (this server's backend, "
                           f"{server_backend}) or 'ros'")
    external = experiment.system.type == TYPE_NAME
    if not (backend == "ros" or simulators or (backend == "" and (server_backend == "ros" or external))):
        if external:  # only an explicit other backend gets here
            raise RequestError("backend", f"experiment {experiment.name!r} is simulated by ROS nodes (system.type "
                               "ros): set backend to 'ros' or name its nodes in simulators")
        return None
    try:
        names = check_simulator_names(simulators, "simulators")
    except ValueError as exc:
        raise RequestError("simulators", str(exc).partition(": ")[2]) from None
    # the experiment's system.settings.simulators were checked (a list of names) with its system
    names = names or list(server_simulators) or [n.strip() for n in experiment.system.settings.get("simulators", [])]
    if names:
        if design_given:
            raise RequestError("parameter_names", f"running simulators {names} keep their own design; set their "
                               "parameters on the nodes, or leave simulators empty to have them spawned")
        return ExternalSimulators(names)
    if external:
        raise RequestError("simulators", f"experiment {experiment.name!r} is simulated by running nodes (system.type "
                           "ros): name them in simulators, the server parameter simulators or the experiment's "
                           "system.settings.simulators")
    return SpawnedSimulators(os.path.abspath(experiment.source) if experiment.source else experiment.name,
                             workers, parameters)
