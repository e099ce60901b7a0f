"""The ``ros`` evaluation backend: trials as ``evaluate`` requests to simulator nodes.

Each slot of the core dispatcher (``core/evaluation/dispatcher.py``) is one simulator node;
the dispatcher keeps what it does for every backend (one trial in flight per simulator, the
stop rule, ``trial_timeout``, retries, cancel), this module only moves trials over DDS:
``send`` is an async ``Evaluate`` call, ``poll`` returns what the answers and a monitor
thread reported. A simulator that dies (its process exits, its service leaves the graph) or
stops answering (``trial_timeout``: retried once elsewhere, ``Backend.retry_timeouts``) loses
its trial to another simulator. Simulators come from :class:`SpawnedSimulators` (processes
this backend starts and always stops; each exits when our end of its stdin closes, so none
outlives a killed server) or :class:`ExternalSimulators` (running nodes, by name). The
contract a node must meet is docs/simulator_contract.md.
"""

from __future__ import annotations

import itertools
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from robustness_interfaces.msg import Disturbance
from robustness_interfaces.srv import Evaluate

from ..core.evaluation.backend import Backend, Broken, Died, Done, Failed, Started, WorkerGone
from ..core.evaluation.contract import PoolError, check_trial_timeout
from ..core.evaluation.dispatcher import DispatchedPool
from ..core.evaluation.trials import Task
from ..core.model.system import TrialResult

MONITOR_PERIOD = 0.05   # s between checks of the simulators' processes and services
STARTUP_DEATHS = 3      # spawned simulators dying before they answer, in a row, that break the pool
STOP_TIMEOUT = 10.0     # s a stopped simulator gets to exit cleanly before SIGKILL


def service_name(simulator: str) -> str:
    """The ``evaluate`` service of a simulator named by its namespace (``/sim_a`` -> ``/sim_a/evaluate``)."""
    name = simulator.strip()
    if not name.startswith("/"):
        name = "/" + name
    return name.rstrip("/") + "/evaluate"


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
            _close_stdin(proc)
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + STOP_TIMEOUT
        for proc in processes:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _close_stdin(proc: subprocess.Popen) -> None:
    try:
        if proc.stdin is not None:
            proc.stdin.close()
    except OSError:
        pass


@dataclass
class _Sim:
    """One slot's current simulator."""

    name: str
    client: object
    process: subprocess.Popen | None
    since: float = field(default_factory=time.monotonic)
    ready: bool = False     # its evaluate service was found
    gone: bool = False      # its death was reported (until the slot is restarted)
    retired: str = ""       # why it is no longer used ("" = in use)
    futures: list = field(default_factory=list)  # requests in flight
    task: int | None = None
    answers: dict = field(default_factory=dict)  # trial index in the task -> TrialResult
    expected: int = 0


class RosBackend(Backend):
    """Slots that are simulator nodes (see the module docstring). Its own node, in
    ``context``, spun by its own thread, holds the service clients."""

    retry_timeouts = True

    def __init__(self, simulators, names: Sequence[str], *, context=None, parameters=None,
                 startup_timeout: float = 120.0):
        self.size = simulators.size
        self.simulators = simulators
        self.names = list(names)                 # the experiment's disturbance dimensions, in order
        self.parameters = dict(parameters or {})  # the design every simulator runs
        self.startup_timeout = startup_timeout
        self._events: queue.Queue = queue.Queue()
        self._lock = threading.RLock()  # a cancelled future calls back in the cancelling thread
        self._closed = threading.Event()
        self._startup_deaths = 0
        self._broken = False
        self._node = Node(f"minrad_ros_backend_{uuid.uuid4().hex[:8]}", context=context)
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self._node)
        self._spinner = threading.Thread(target=self._spin, name="ros-backend-spin", daemon=True)
        self._spinner.start()
        self._generations = itertools.count()
        self._sims: list[_Sim] = [self._start(slot) for slot in range(self.size)]
        self._monitor = threading.Thread(target=self._watch, name="ros-backend-monitor", daemon=True)
        self._monitor.start()

    # -- the Backend interface ------------------------------------------------------

    def started(self, slot: int) -> bool:
        sim = self._sims[slot]
        return sim.ready and not sim.gone and not sim.retired

    def send(self, slot: int, task: Task) -> None:
        with self._lock:
            sim = self._sims[slot]
            if sim.gone or sim.retired:
                raise WorkerGone(sim.name)
            if dict(task.parameters) != self.parameters:
                self._events.put(Failed(slot, task.id, PoolError(
                    f"simulator {sim.name} runs the design {self.parameters}, the trials asked for "
                    f"{dict(task.parameters)}")))
                return
            sim.task, sim.answers, sim.expected = task.id, {}, len(task.disturbances)
            self._events.put(Started(slot, task.id))
            for i, values in enumerate(task.disturbances):
                request = Evaluate.Request(disturbance=Disturbance(names=self.names,
                                                                   values=[float(v) for v in values]))
                future = sim.client.call_async(request)
                sim.futures.append(future)
                future.add_done_callback(lambda f, s=sim, t=task.id, i=i: self._answered(s, t, i, f))

    def poll(self, timeout: float | None) -> list:
        events = []
        try:
            events.append(self._events.get(timeout=timeout) if timeout is None or timeout > 0
                          else self._events.get_nowait())
        except queue.Empty:
            return []
        while True:
            try:
                events.append(self._events.get_nowait())
            except queue.Empty:
                return [e for e in events if e is not None]

    def wake(self) -> None:
        self._events.put(None)

    def restart(self, slot: int) -> None:
        """Spawned: stop the slot's simulator and start a fresh one under a new name.
        External: set it aside (it is not ours to restart)."""
        with self._lock:
            old = self._sims[slot]
            self._drop(old)
            if not self.simulators.replaceable:
                old.retired = old.retired or "it died or stopped answering"
                self._node.get_logger().warning(f"simulator {old.name}: {old.retired}; not used again in this run")
                self._check_some_left()
                return
        if old.process is not None:  # dead, or hung past trial_timeout: no polite stop
            _close_stdin(old.process)
            old.process.kill()
            old.process.wait()
        with self._lock:
            if not self._closed.is_set():
                self._sims[slot] = self._start(slot)

    def worker_pids(self) -> list[int]:
        return [s.process.pid for s in self._sims if s.process is not None]

    def simulator_names(self) -> list[str]:
        """The slots' current simulators (tests and diagnostics)."""
        return [s.name for s in self._sims]

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        self._monitor.join(timeout=5)
        with self._lock:
            for sim in self._sims:
                self._drop(sim)
        self.simulators.stop([s.process for s in self._sims if s.process is not None])
        self._executor.shutdown(timeout_sec=5.0)
        self._spinner.join(timeout=5)
        self._node.destroy_node()

    # -- inside -------------------------------------------------------------------------

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception:  # the context shut down under us (Ctrl-C): the pool's owner closes it
            if not self._closed.is_set() and self._node.context.ok():
                raise

    def _start(self, slot: int) -> _Sim:
        name, process = self.simulators.start(slot, next(self._generations))
        client = self._node.create_client(Evaluate, service_name(name))
        return _Sim(name, client, process)

    def _drop(self, sim: _Sim) -> None:
        """Forget its requests in flight (their answers, if any come, are ignored) and its client."""
        for future in sim.futures:
            sim.client.remove_pending_request(future)
            future.cancel()
        sim.futures.clear()
        sim.task = None
        if sim.client is not None:
            self._node.destroy_client(sim.client)
            sim.client = None

    def _current(self, sim: _Sim) -> int | None:
        for slot, s in enumerate(self._sims):
            if s is sim:
                return slot
        return None

    def _answered(self, sim: _Sim, task_id: int, index: int, future) -> None:
        """An answer (in the executor's thread): a result, or a bad answer that fails the run
        naming the node."""
        if future.cancelled():  # given up on (cancel() calls back at once, under our lock)
            return
        with self._lock:
            slot = self._current(sim)
            if slot is None or sim.task != task_id:
                return
            if future in sim.futures:
                sim.futures.remove(future)
            try:
                result = self._result(sim, future.result())
            except _BadAnswer as exc:
                sim.task = None
                self._events.put(Failed(slot, task_id, PoolError(str(exc))))
                return
            sim.answers[index] = result
            if len(sim.answers) == sim.expected:
                sim.task = None
                self._events.put(Done(slot, task_id, [sim.answers[i] for i in range(sim.expected)], False))

    def _result(self, sim: _Sim, response) -> TrialResult:
        if response is None:
            raise _BadAnswer(f"simulator {sim.name}: evaluate returned no response")
        if not response.success:
            raise _BadAnswer(f"simulator {sim.name}: evaluate refused the trial: {response.message or '(no message)'}")
        outcome = response.outcome
        if list(outcome.names) and list(outcome.names) != self.names:
            raise _BadAnswer(f"simulator {sim.name}: its outcome names the dimensions {list(outcome.names)}, "
                             f"the experiment has {self.names} (is it simulating another experiment?)")
        if not outcome.recovered and not outcome.reason:
            raise _BadAnswer(f"simulator {sim.name}: a failed outcome must say why (outcome.reason is empty)")
        result = TrialResult(recovered=bool(outcome.recovered), reason="" if outcome.recovered else outcome.reason,
                             sim_duration=float(outcome.sim_duration), wall_duration=float(outcome.wall_duration))
        if response.warnings:
            result.info["system_warnings"] = [f"{w}" for w in response.warnings]
        return result

    def _watch(self) -> None:
        """Find simulators' services as they come up; report deaths and start-ups that never end."""
        while not self._closed.wait(MONITOR_PERIOD):
            try:
                self._check_simulators()
            except Exception:  # the context shut down under us (SIGINT, SIGTERM): the owner closes the pool
                if self._closed.is_set() or not self._node.context.ok():
                    return
                raise

    def _check_simulators(self) -> None:
        """One look at every simulator (see :meth:`_watch`)."""
        with self._lock:
            for slot, sim in enumerate(self._sims):
                if sim.gone or sim.retired or sim.client is None:
                    continue
                exited = sim.process is not None and sim.process.poll() is not None
                if not sim.ready:
                    if exited:
                        self._died_at_startup(slot, sim)
                    elif sim.client.service_is_ready():
                        sim.ready = True
                        self._startup_deaths = 0
                        self._events.put(None)  # the dispatcher may send it work now
                    elif time.monotonic() - sim.since > self.startup_timeout:
                        sim.retired = (f"no service {service_name(sim.name)} within {self.startup_timeout:g} s")
                        self._node.get_logger().error(f"simulator {sim.name}: {sim.retired}")
                        if sim.process is not None:
                            _close_stdin(sim.process)
                            sim.process.kill()
                        self._check_some_left()
                elif exited or not sim.client.service_is_ready():
                    sim.gone = True
                    why = f"exited ({sim.process.returncode})" if exited else "left the ROS graph"
                    self._node.get_logger().warning(f"simulator {sim.name} {why}; its trials run elsewhere")
                    self._events.put(Died(slot))

    def _died_at_startup(self, slot: int, sim: _Sim) -> None:
        sim.gone = True
        self._startup_deaths += 1
        self._node.get_logger().error(f"simulator {sim.name} exited ({sim.process.returncode}) before it offered "
                                      "evaluate (its errors are above in this log)")
        if self._startup_deaths >= STARTUP_DEATHS:
            self._broken = True
            self._events.put(Broken(PoolError(
                f"simulator_node processes exit at start-up ({self._startup_deaths} in a row, the last "
                f"{sim.name} with code {sim.process.returncode}); their errors are in the server's log")))
        else:
            self._events.put(Died(slot))

    def _check_some_left(self) -> None:
        if not self._broken and all(s.retired for s in self._sims):
            self._broken = True
            why = "; ".join(f"{s.name}: {s.retired}" for s in self._sims)
            self._events.put(Broken(PoolError(f"no simulator left to run trials ({why})")))


class _BadAnswer(Exception):
    """A simulator's answer that breaks the contract."""


class RosPool(DispatchedPool):
    """An evaluation pool whose workers are simulator nodes (the pool contract of
    ``core/evaluation/contract.py``); close it to stop the simulators it spawned."""

    def __init__(self, simulators, names: Sequence[str], *, context=None, parameters=None,
                 trial_timeout: float | None = None, startup_timeout: float = 120.0):
        check_trial_timeout(trial_timeout)
        self.ros = RosBackend(simulators, names, context=context, parameters=parameters,
                              startup_timeout=startup_timeout)
        super().__init__(self.ros, trial_timeout=trial_timeout, name="robustness-ros-pool")


def goal_simulators(experiment, parameters: Mapping[str, float], *, backend: str = "",
                    simulators: Sequence[str] = (), server_backend: str = "process",
                    server_simulators: Sequence[str] = (), workers: int = 1, design_given: bool = False):
    """Where a goal's trials run (an experiment of ``system.type: ros`` implies the ros
    backend): ``None`` (the server's shared pool), running nodes
    (:class:`ExternalSimulators`: the goal's ``simulators``, else the server's, else the
    experiment's ``system.settings.simulators``) or ``workers`` spawned ``simulator_node``
    processes of the experiment with the goal's design. An impossible choice is a RequestError naming the goal field."""
    from ..core.minrad.settings import RequestError
    from ..core.systems.external import TYPE_NAME, simulator_names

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
    names = names or list(server_simulators) or simulator_names(experiment)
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
