"""The ``ros`` evaluation backend: trials as ``evaluate`` requests to simulator nodes.

Each slot of the core dispatcher (``core/evaluation/dispatcher.py``) is one simulator node;
the dispatcher keeps what it does for every backend (one trial in flight per simulator, the
stop rule, ``trial_timeout``, retries, cancel), this module only moves trials over DDS:
``send`` is an async ``Evaluate`` call, ``poll`` returns what the answers and a monitor
thread reported. A simulator that dies (its process exits, its service leaves the graph) or
stops answering (``trial_timeout``: retried once elsewhere, ``Backend.retry_timeouts``) loses
its trial to another simulator. A running simulator is looked up in the graph by its name
(namespace or node name, :func:`.simulators.find_evaluate`); one that is not there after
:data:`NAMED_DISCOVERY` s while other Evaluate services are is set aside at once, naming
those; while none is, and while a spawned one starts, a line every :data:`PROGRESS_EVERY` s
says what is awaited, until ``startup_timeout``. Where the simulators come from (spawned
processes or running nodes) is :mod:`.simulators`. The contract a node must meet is
docs/simulator_contract.md.
"""

from __future__ import annotations

import itertools
import queue
import subprocess
import threading
import time
import uuid
from collections.abc import Sequence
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
from .simulators import close_stdin, describe_services, evaluate_services, find_evaluate, service_name

MONITOR_PERIOD = 0.05   # s between checks of the simulators' processes and services
STARTUP_DEATHS = 3      # spawned simulators dying before they answer, in a row, that break the pool
NAMED_DISCOVERY = 5.0   # s a running simulator's name gets to appear in the graph when others are there
PROGRESS_EVERY = 10.0   # s between the lines that say a simulator is still awaited


@dataclass
class _Sim:
    """One slot's current simulator."""

    name: str
    client: object          # None until a running simulator's service is found in the graph
    process: subprocess.Popen | None
    since: float = field(default_factory=time.monotonic)
    reported: float = 0.0   # when the last "still awaited" line was written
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
            close_stdin(old.process)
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
        client = self._node.create_client(Evaluate, service_name(name)) if process is not None else None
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
            if slot is None or sim.task != task_id or sim.gone:  # (a gone simulator's trials run elsewhere)
                return
            if future in sim.futures:
                sim.futures.remove(future)
            if _stopping(future.result()):  # the node is going (SIGINT, SIGTERM): a death, not an answer
                if not sim.gone:
                    sim.gone = True
                    self._node.get_logger().warning(f"simulator {sim.name} is shutting down; its trials run elsewhere")
                    self._events.put(Died(slot))
                return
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
                if sim.gone or sim.retired:
                    continue
                exited = sim.process is not None and sim.process.poll() is not None
                if not sim.ready:
                    if exited:
                        self._died_at_startup(slot, sim)
                    elif sim.client is None:
                        self._look_up(sim)
                    elif sim.client.service_is_ready():
                        sim.ready = True
                        self._startup_deaths = 0
                        self._events.put(None)  # the dispatcher may send it work now
                    elif time.monotonic() - sim.since > self.startup_timeout:
                        self._retire(sim, f"no service {service_name(sim.name)} within {self.startup_timeout:g} s")
                    else:
                        self._still_awaited(sim, f"starting (process {sim.process.pid}), its service "
                                                 f"{service_name(sim.name)} not offered yet")
                elif exited or not sim.client.service_is_ready():
                    sim.gone = True
                    why = f"exited ({sim.process.returncode})" if exited else "left the ROS graph"
                    self._node.get_logger().warning(f"simulator {sim.name} {why}; its trials run elsewhere")
                    self._events.put(Died(slot))

    def _look_up(self, sim: _Sim) -> None:
        """Find a running simulator's Evaluate service by its name; set it aside when it is not
        there but others are (a wrong name), or after ``startup_timeout``."""
        services = evaluate_services(self._node)  # one look: the decision below and its message agree
        service = find_evaluate(services, sim.name)
        if service is not None:
            sim.client = self._node.create_client(Evaluate, service)
            if service != service_name(sim.name):
                self._node.get_logger().info(f"simulator {sim.name}: its Evaluate service is {service}")
            return
        waited = time.monotonic() - sim.since
        what = (f"not in the graph (no service {service_name(sim.name)}, no node {sim.name} offering "
                f"Evaluate); {describe_services(services)}")
        if (services and waited > NAMED_DISCOVERY) or waited > self.startup_timeout:
            self._retire(sim, what)
        else:
            self._still_awaited(sim, what)

    def _still_awaited(self, sim: _Sim, what: str) -> None:
        """A line every :data:`PROGRESS_EVERY` s about a simulator that is not ready yet."""
        now = time.monotonic()
        if now - max(sim.since, sim.reported) >= PROGRESS_EVERY:
            sim.reported = now
            self._node.get_logger().info(f"simulator {sim.name}: {what} ({now - sim.since:.0f} s of "
                                         f"{self.startup_timeout:g} s)")

    def _retire(self, sim: _Sim, why: str) -> None:
        """Set a simulator that never became ready aside (a spawned one is killed)."""
        sim.retired = why
        self._node.get_logger().error(f"simulator {sim.name}: {why}")
        if sim.process is not None:
            close_stdin(sim.process)
            sim.process.kill()
        self._check_some_left()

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


def _stopping(response) -> bool:
    """A refusal that says the node is shutting down (docs/simulator_contract.md, section 3)."""
    return response is not None and not response.success and "shutting down" in response.message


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
