"""minrad_server's ros backend over real DDS: trials as evaluate requests to simulator nodes.

Spawned simulator_node processes give the radii of the process backend for the same seed
(pendulum, laikago_push); the external example node (examples/pendulum_sim_node.py, which
imports nothing of robustness_ros) is measured like the built-in pendulum; a simulator
SIGKILLed or SIGSTOPped mid-goal loses no trial (they re-run on another); cancel and the goal's
end stop the spawned simulators (no orphan); bad answers and bad fields are errors naming the
node or the goal field. Every verdict waits on events (feedback, process exits), not on speed.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from robustness_interfaces.action import MinRad

from .nodes import (
    ROOT,
    alive,
    allow_files,
    children_of,
    goal_client,
    node_process,
    send,
    stop_process,
    wait_for,
    wait_future,
)

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]
SERVER = "robustness_ros.nodes.minrad_server"
EXAMPLE = ROOT / "examples" / "pendulum_sim_node.py"
EXAMPLE_YAML = str(ROOT / "examples" / "pendulum_sim.yaml")


def core_minrad(experiment: str, workers: int = 2, **request):
    """The reference: the same request through the core's process pool."""
    from robustness_ros.core.evaluation import ProcessPool
    from robustness_ros.core.minrad.run import MinRadRun

    with ProcessPool(workers) as pool:
        return MinRadRun.from_request(experiment, log_mode="off", **request).execute(pool)


def same_answer(result, expected) -> None:
    assert result.success, result.message
    assert (result.radius_lower, result.radius_upper) == (expected.radius, expected.radius_upper)
    assert list(result.history) == [h.radius for h in expected.history]
    assert list(result.history_recovered) == [h.all_recovered for h in expected.history]
    assert result.simulations == expected.simulations


def simulators_of(pid: int) -> list[int]:
    """The simulator_node processes a server started."""
    out = []
    for child in children_of(pid):
        try:
            if b"simulator_node" in Path(f"/proc/{child}/cmdline").read_bytes():
                out.append(child)
        except OSError:
            pass
    return out


def example_module():
    """examples/pendulum_sim_node.py imported as a module (its Pendulum class, no node)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("pendulum_sim_node", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def slow_experiment(directory: Path, sleep: float) -> str:
    """analytic_ball (R* = 0.4) whose trials each sleep ``sleep`` s: a goal long enough to act in."""
    doc = yaml.safe_load((ROOT / "config" / "analytic_ball.yaml").read_text())
    doc["name"] = "slow_ball"
    doc["system"]["settings"].update(sleep=sleep, batch=False)
    path = Path(directory).resolve() / "slow_ball.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    return tmp_path_factory.mktemp("ros_backend")


@pytest.fixture(scope="module")
def server(tmp):
    with node_process(SERVER, "workers:=2", f"log_directory:={tmp / 'logs'}", "log_mode:='off'",
                      *allow_files(tmp, ROOT / "examples"),
                      "simulator_timeout:=60.0", stderr_path=tmp / "server.err") as proc:
        yield proc
    err = (tmp / "server.err").read_text()
    assert "Traceback" not in err, err[-3000:]
    assert not simulators_of(proc.pid)


@pytest.fixture(scope="module")
def client(server, tmp):
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    with goal_client(context, MinRad, "minrad", "test_ros_backend_client",
                     detail=lambda: (tmp / "server.err").read_text()[-2000:]) as action:
        yield action
    rclpy.shutdown(context=context)


@pytest.fixture
def example_nodes(tmp):
    """Start example pendulum nodes under the given names; stopped (SIGINT) afterwards."""
    procs = []

    def start(*names):
        for name in names:
            args = [sys.executable, str(EXAMPLE), "--ros-args", "-r", f"__node:={name.strip('/')}"]
            procs.append(subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL,
                                          stderr=open(tmp / f"{name.strip('/')}.err", "w")))  # noqa: SIM115
        return procs

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGCONT)  # a SIGSTOPped one must run to take the SIGINT
        stop_process(proc)


def run_goal(action, goal, timeout=240.0, feedback=None):
    _, result_future = send(action, goal, feedback)
    return wait_future(result_future, timeout).result


@pytest.mark.parametrize("experiment", ["pendulum", "laikago_push", "laikago_push_mujoco", "a1_push_mujoco"])
def test_spawned_simulators_give_the_process_backends_radii(client, server, experiment):
    result = run_goal(client, MinRad.Goal(experiment=experiment, samples=4, iterations=3, seed=3, backend="ros"))
    same_answer(result, core_minrad(experiment, samples=4, iterations=3, seed=3))
    # the goal's simulators ended with it
    assert wait_for(lambda: not simulators_of(server.pid), 30.0), simulators_of(server.pid)


def test_the_external_example_node_is_measured_like_the_built_in_pendulum(client, example_nodes):
    example_nodes("/pendulum_sim")
    for seed in (1, 2):
        result = run_goal(client, MinRad.Goal(experiment=EXAMPLE_YAML, samples=8, iterations=5, seed=seed))
        same_answer(result, core_minrad("pendulum", samples=8, iterations=5, seed=seed))
        assert result.closest_failure_norm > 0 and result.certified


def test_the_example_integrates_like_the_built_in_pendulum_trial_by_trial():
    """Independent of minRad: the example's Pendulum class against the built-in system."""
    import numpy as np

    from robustness_ros.core.model.experiment import load_experiment
    from robustness_ros.core.systems import build_system

    module = example_module()
    mine, builtin = module.Pendulum(), build_system(load_experiment("pendulum"))
    assert tuple(mine.state) == tuple(builtin.start_state)  # bit for bit: the same operations in the same order
    rng = np.random.default_rng(0)
    disturbances = rng.uniform([-3.0, -10.0], [3.0, 10.0], size=(200, 2))
    outcomes = {True: 0, False: 0}
    for d in disturbances:
        expected = builtin.run_trial(d)
        recovered, reason, sim = mine.trial(list(d))
        assert (recovered, reason, sim) == (expected.recovered, expected.reason, expected.sim_duration), d
        outcomes[recovered] += 1
    assert outcomes[True] and outcomes[False]  # both outcomes were compared


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_simulator_killed_mid_goal_loses_no_trial_and_leaves_no_orphan(client, server, tmp, sig):
    """The victim is a simulator heard starting a trial (its status says RECOVERING): it is
    SIGKILLed (or SIGTERMed: it refuses what comes while it stops, "shutting down") with a
    request in flight, which then runs on another simulator."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile

    from robustness_interfaces.msg import SimulatorStatus

    from .nodes import Spinner

    slow = slow_experiment(tmp, sleep=0.5)
    expected = core_minrad(slow, samples=4, iterations=3, seed=5)
    context = Context()
    rclpy.init(context=context)
    node = Node("test_status_watch", context=context)
    spinner = Spinner(SingleThreadedExecutor(context=context))
    spinner.executor.add_node(node)
    subscriptions, busy = {}, []

    def heard_a_trial() -> bool:
        for topic, _ in node.get_topic_names_and_types():
            if topic.startswith("/minrad_sim_") and topic.endswith("/status") and topic not in subscriptions:
                subscriptions[topic] = node.create_subscription(
                    SimulatorStatus, topic,
                    lambda m, t=topic: busy.append(t) if m.state == SimulatorStatus.RECOVERING else None,
                    QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        return bool(busy)

    try:
        _, result_future = send(client, MinRad.Goal(experiment=slow, samples=4, iterations=3, seed=5, backend="ros"))
        assert wait_for(heard_a_trial, 120.0), "no simulator was heard running a trial"
        namespace = busy[0].rsplit("/", 1)[0]
        victim = next(p for p in simulators_of(server.pid)
                      if f"__ns:={namespace}".encode() in Path(f"/proc/{p}/cmdline").read_bytes())
        os.kill(victim, sig)
        result = wait_future(result_future, 240.0).result
    finally:
        spinner.stop()
        node.destroy_node()
        rclpy.shutdown(context=context)
    same_answer(result, expected)  # no trial was lost (none became "worker_died")
    assert not alive(victim)
    if sig == signal.SIGKILL:
        assert f"simulator {namespace} exited (-9); its trials run elsewhere" in (tmp / "server.err").read_text()
    assert wait_for(lambda: not simulators_of(server.pid), 30.0), simulators_of(server.pid)


def test_cancel_stops_the_goals_simulators(client, server, tmp):
    slow = slow_experiment(tmp, sleep=0.2)
    feedback = []
    handle, result_future = send(client, MinRad.Goal(experiment=slow, samples=40, iterations=8, seed=1,
                                                     backend="ros"), lambda m: feedback.append(m))
    assert wait_for(lambda: feedback, 120.0), "no feedback before cancelling"
    sims = simulators_of(server.pid)
    assert len(sims) == 2
    wait_future(handle.cancel_goal_async(), 10.0)
    response = wait_future(result_future, 60.0)
    assert response.result.cancelled
    assert response.result.simulations < 40 * 8
    # the in-flight requests ended with their simulators
    assert wait_for(lambda: not any(alive(p) for p in sims), 30.0)
    assert server.poll() is None


def test_a_simulator_that_stops_answering_has_its_trial_run_on_another(tmp, example_nodes):
    """SIGSTOP: the node stays in the graph but answers nothing; after trial_timeout its trial
    runs on the other node and the answer is the reference."""
    import rclpy
    from rclpy.context import Context

    procs = example_nodes("/sim_a", "/sim_b")
    with node_process(SERVER, "trial_timeout:=3.0", "simulators:=['/sim_a', '/sim_b']", f"log_directory:={tmp / 'stop'}",
                      stderr_path=tmp / "stop_server.err", remaps=("__ns:=/stop",)) as server:
        context = Context()
        rclpy.init(context=context)
        try:
            with goal_client(context, MinRad, "/stop/minrad", "test_stop_client") as action:
                # a goal on /sim_a alone first: the server has discovered it when it answers, so
                # once stopped it stays in the server's graph, offering a service that never answers
                warm_up = run_goal(action, MinRad.Goal(experiment=EXAMPLE_YAML, samples=2, iterations=1, seed=2,
                                                       simulators=["/sim_a"]))
                assert warm_up.success, warm_up.message
                os.kill(procs[0].pid, signal.SIGSTOP)
                # (stopped before the goal, not on its first feedback: a feedback delivered late on a
                # busy machine could land after the last trial, and nothing would be tested)
                result = run_goal(action, MinRad.Goal(experiment=EXAMPLE_YAML, samples=64, iterations=8, seed=2))
        finally:
            rclpy.shutdown(context=context)
        same_answer(result, core_minrad("pendulum", samples=64, iterations=8, seed=2))
        assert server.poll() is None
    # the run's log (mode all) holds every decided trial, with no trajectory (evaluate returns outcomes only)
    from robustness_ros.core.logs.reader import open_log

    log = open_log(result.log_path)
    assert Path(result.log_path).parent == (tmp / "stop").resolve()
    assert sum(t.counted for t in log.trials) == result.simulations  # and trials past a failure, not counted
    assert [t.recovered for t in log.trials].count(False) >= 1
    assert not any(log.trajectory_steps().values())
    assert "simulator /sim_a: it died or stopped answering" in (tmp / "stop_server.err").read_text()


def test_the_example_applies_a_changed_design_at_reset(tmp, example_nodes):
    """An external simulator keeps its own design: `ros2 param set` then `reset` changes it,
    and its trials follow the new physics (checked against the example's own class)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from std_srvs.srv import Trigger

    from robustness_interfaces.msg import Disturbance
    from robustness_interfaces.srv import Evaluate

    from .nodes import Spinner, call

    module = example_module()
    stiff, loose = module.Pendulum(damping=1.0), module.Pendulum(damping=0.2)
    velocity = next(v for v in (4.0, 4.5, 5.0, 5.5, 6.0) if stiff.trial([0.0, v])[0] and not loose.trial([0.0, v])[0])
    example_nodes("/pendulum_design")
    context = Context()
    rclpy.init(context=context)
    node = Node("test_example_reset", context=context)
    spinner = Spinner(SingleThreadedExecutor(context=context))
    spinner.executor.add_node(node)
    try:
        evaluate = node.create_client(Evaluate, "/pendulum_design/evaluate")
        reset = node.create_client(Trigger, "/pendulum_design/reset")
        params = AsyncParameterClient(node, "/pendulum_design")
        assert evaluate.wait_for_service(timeout_sec=60.0) and reset.wait_for_service(timeout_sec=60.0)
        assert params.wait_for_services(timeout_sec=60.0)
        push = Evaluate.Request(disturbance=Disturbance(names=["angle", "velocity"], values=[0.0, velocity]))
        assert call(evaluate, push, 60.0).outcome.recovered  # damping 1.0
        done = wait_future(params.set_parameters([Parameter("damping", value=0.2)]), 60.0)
        assert all(r.successful for r in done.results)
        assert call(evaluate, push, 60.0).outcome.recovered, "a parameter change took effect before reset"
        answer = call(reset, Trigger.Request(), 60.0)
        assert answer.success and answer.message.startswith("settled at"), answer.message
        after = call(evaluate, push, 60.0).outcome
        assert (after.recovered, after.reason) == (False, loose.trial([0.0, velocity])[1])
    finally:
        spinner.stop()
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_a_bad_answer_fails_the_goal_naming_the_node(client, example_nodes, tmp):
    example_nodes("/pendulum_sim")
    doc = yaml.safe_load(Path(EXAMPLE_YAML).read_text())
    doc["disturbances"][0]["name"] = "push"  # the node knows angle and velocity only
    path = tmp / "wrong_names.yaml"
    path.write_text(yaml.safe_dump(doc))
    result = run_goal(client, MinRad.Goal(experiment=str(path), samples=4, iterations=3, seed=1))
    assert not result.success
    assert "simulator /pendulum_sim: evaluate refused the trial: disturbance: expected values for" in result.message


def test_a_missing_simulator_is_an_error_naming_it(tmp):
    import rclpy
    from rclpy.context import Context

    with node_process(SERVER, "simulator_timeout:=2.0", "log_mode:='off'", stderr_path=tmp / "missing.err",
                      remaps=("__ns:=/missing",)):
        context = Context()
        rclpy.init(context=context)
        try:
            with goal_client(context, MinRad, "/missing/minrad", "test_missing_client") as action:
                result = run_goal(action, MinRad.Goal(experiment=EXAMPLE_YAML, simulators=["/nobody"], samples=4,
                                                      iterations=3))
        finally:
            rclpy.shutdown(context=context)
    assert not result.success
    assert "no simulator left to run trials (/nobody: not in the graph (no service /nobody/evaluate, no node " \
           "/nobody offering Evaluate)" in result.message, result.message


def test_a_simulator_is_named_by_its_namespace_or_its_node_name(client, tmp):
    """simulator_node under __ns:=/robot1 offers /robot1/evaluate: `/robot1` and
    `/robot1/simulator_node` name it alike; both goals give the built-in pendulum's answer."""
    expected = core_minrad("pendulum", samples=4, iterations=2, seed=6)
    with node_process("robustness_ros.nodes.simulator_node", "experiment:=pendulum", "rate:=5.0",
                      stderr_path=tmp / "robot1.err", remaps=("__ns:=/robot1",)):
        for name in ("/robot1", "/robot1/simulator_node"):
            result = run_goal(client, MinRad.Goal(experiment="pendulum", simulators=[name], samples=4, iterations=2,
                                                  seed=6))
            same_answer(result, expected)


def test_a_wrong_simulator_name_fails_within_seconds_naming_the_services_there(client, example_nodes):
    import time

    example_nodes("/pendulum_sim")
    ok = run_goal(client, MinRad.Goal(experiment=EXAMPLE_YAML, samples=2, iterations=1, seed=1))  # it is up
    assert ok.success, ok.message
    start = time.monotonic()
    result = run_goal(client, MinRad.Goal(experiment=EXAMPLE_YAML, simulators=["/pendulum_simm"], samples=4,
                                          iterations=3))
    took = time.monotonic() - start
    assert not result.success
    assert "/pendulum_simm: not in the graph" in result.message, result.message
    assert "Evaluate services in the graph: /pendulum_sim/evaluate (node /pendulum_sim)" in result.message
    assert took < 10.0, f"{took:.1f} s"


def test_a_slow_simulator_gets_progress_lines_then_runs_the_goal(tmp, example_nodes):
    """Nothing offers Evaluate yet: the server waits (a line every 10 s says for what), and the
    goal runs once the node is up."""
    import rclpy
    from rclpy.context import Context

    err = tmp / "slow_server.err"
    with node_process(SERVER, "log_mode:='off'", stderr_path=err, remaps=("__ns:=/slow",)):
        context = Context()
        rclpy.init(context=context)
        try:
            with goal_client(context, MinRad, "/slow/minrad", "test_slow_client") as action:
                _, future = send(action, MinRad.Goal(experiment=EXAMPLE_YAML, simulators=["/late_sim"], samples=4,
                                                     iterations=2, seed=3))
                assert wait_for(lambda: "simulator /late_sim: not in the graph" in err.read_text(), 60.0)
                example_nodes("/late_sim")
                result = wait_future(future, 120.0).result
        finally:
            rclpy.shutdown(context=context)
    same_answer(result, core_minrad("pendulum", samples=4, iterations=2, seed=3))


@pytest.mark.parametrize(("fields", "named"), [
    ({"experiment": "pendulum", "backend": "ray"}, "goal.backend: 'ray'"),
    ({"experiment": EXAMPLE_YAML, "backend": "process"},
     "goal.backend: experiment 'pendulum_sim' is simulated by ROS nodes (system.type ros)"),
    ({"experiment": "pendulum", "simulators": ["/a", "/a"]}, "goal.simulators: a simulator is named twice"),
    ({"experiment": "pendulum", "simulators": ["/a"], "parameter_names": ["damping"], "parameter_values": [2.0]},
     "goal.parameter_names: running simulators ['/a'] keep their own design"),
])
def test_bad_backend_fields_are_rejected_naming_the_field(client, fields, named):
    result = run_goal(client, MinRad.Goal(samples=4, iterations=3, **fields))
    assert not result.success
    assert named in result.message, result.message



def test_robustness_send_minrad_names_the_simulators(client, example_nodes):
    """The embedded set-up's client sends the goal fields too (--simulator, --backend)."""
    import json

    example_nodes("/sim_cli")
    sent = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "send", "minrad", EXAMPLE_YAML, "--simulator",
                           "/sim_cli", "--samples", "4", "--iterations", "3", "--seed", "4", "--json"], cwd=ROOT,
                          capture_output=True, text=True, timeout=240)
    assert sent.returncode == 0, sent.stderr[-2000:]
    result = json.loads(sent.stdout)
    expected = core_minrad("pendulum", samples=4, iterations=3, seed=4)
    assert (result["radius_lower"], result["radius_upper"]) == (expected.radius, expected.radius_upper)


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGKILL])
def test_a_server_stopped_or_killed_mid_goal_leaves_no_simulator(tmp, stop):
    """SIGINT: the server stops its goal's simulators; SIGKILL: they see their stdin close and exit."""
    import rclpy
    from rclpy.context import Context

    slow = slow_experiment(tmp, sleep=0.2)
    ns = f"/killed_{stop.name.lower()}"
    with node_process(SERVER, "workers:=2", "log_mode:='off'", *allow_files(tmp), stderr_path=tmp / f"{stop.name}.err",
                      remaps=(f"__ns:={ns}",)) as server:
        context = Context()
        rclpy.init(context=context)
        try:
            with goal_client(context, MinRad, f"{ns}/minrad", f"test_{stop.name.lower()}_client") as action:
                feedback = []
                send(action, MinRad.Goal(experiment=slow, samples=40, iterations=8, seed=1, backend="ros"),
                     lambda m: feedback.append(m))
                assert wait_for(lambda: feedback, 120.0), "no feedback: the goal never ran"
                sims = simulators_of(server.pid)
                assert len(sims) == 2
                server.send_signal(stop)
                server.wait(timeout=60)
        finally:
            rclpy.shutdown(context=context)
    assert wait_for(lambda: not any(alive(p) for p in sims), 60.0), [p for p in sims if alive(p)]
    if stop == signal.SIGINT:
        assert server.returncode == 0
        assert "Traceback" not in (tmp / f"{stop.name}.err").read_text()
