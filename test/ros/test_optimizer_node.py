"""optimizer_node over real DDS against a real minrad server (both subprocesses): it improves
on the default design of the ellipsoid (default shape 1.0 has R* = 0.5, the optimum 2/3 has
R* = 2/3) and agrees with the core run of the same request; cancel ends every MinRad goal
it had in flight (CANCELED on the server's status topic, its workers go idle); invalid goals
are rejected naming the field."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import pytest
from action_msgs.msg import GoalStatus, GoalStatusArray
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from robustness_interfaces.action import Optimize
from robustness_ros.nodes.goals import GoalClient

from .nodes import Spinner, children_of, go_idle, node_process, send, wait_for, wait_future

pytestmark = pytest.mark.ros

EXPERIMENT = "ellipsoid"


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("optimizer_node")
    with node_process("robustness_ros.nodes.minrad_server", "workers:=2",
                      stderr_path=tmp / "server.err") as server, \
            node_process("robustness_ros.nodes.optimizer_node", f"output_directory:={tmp / 'runs'}",
                         stderr_path=tmp / "optimizer.err") as optimizer:
        server.stderr_path = tmp / "server.err"
        yield server, optimizer


@pytest.fixture
def client(ros_context, nodes):
    node = Node("test_optimize_client", context=ros_context)
    action = GoalClient(node, Optimize, "optimize")
    statuses: dict[bytes, int] = {}
    first_seen: dict[bytes, int] = {}  # a goal first seen finished is an earlier test's
    lock = threading.Lock()

    def on_status(msg: GoalStatusArray):
        with lock:
            for s in msg.status_list:
                goal_id = bytes(s.goal_info.goal_id.uuid)
                statuses[goal_id] = s.status
                first_seen.setdefault(goal_id, s.status)

    qos = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(GoalStatusArray, "/minrad/_action/status", on_status, qos)
    spinner = Spinner(MultiThreadedExecutor(context=ros_context))
    spinner.executor.add_node(node)
    assert action.wait_for_server(timeout_sec=30.0), "optimizer node not discovered over DDS"
    action.minrad_statuses = (statuses, lock)
    action.minrad_first_seen = first_seen
    yield action
    spinner.stop()  # before destroying what the executor waits on
    action.destroy()
    node.destroy_node()


REQUEST = dict(method="cmaes", budget=12, samples=32, iterations=6, seed=3, validate_seeds=2)


@pytest.fixture(scope="module")
def core_reference(tmp_path_factory):
    """REQUEST answered by the core through its own pool (no ROS)."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.optimize.run import optimize_experiment

    with SerialPool() as pool:
        return optimize_experiment(EXPERIMENT, pool, out=tmp_path_factory.mktemp("core") / "run", log_mode="off",
                                   report=False, **REQUEST)


def test_improves_on_the_default_design_and_matches_the_core(client, core_reference):
    feedback = []
    goal = Optimize.Goal(experiment=EXPERIMENT, **REQUEST)
    _, future = send(client, goal, feedback=lambda m: feedback.append(m.feedback))
    result = wait_future(future, 150.0).result
    assert result.success, result.message
    assert list(result.parameter_names) == ["shape"]
    h = 2.0 ** -6
    # the default design shape = 1.0 has R* = 0.5 exactly; the optimum R* = 2/3
    assert result.best_radius_lower >= 0.5 + 2 * h, f"no improvement on the default: {result.best_radius_lower}"
    shape = result.best_parameters[0]
    assert min(shape, (2 - shape) / 2) >= result.best_radius_lower - h  # the radius is true for that design
    assert result.evaluations == 12 and result.generations == 3
    assert [f.generation for f in feedback] == [0, 1, 2]
    assert [f.evaluations for f in feedback] == [4, 8, 12]
    assert all(f.budget == 12 and f.sigma > 0 for f in feedback)
    assert list(result.history_best) == [f.best_radius for f in feedback]
    assert len(result.mean_parameters) == 1
    assert result.report_path.endswith("result.json")
    # the same request through the core's pool gives the same answer (MinRad goals = core minRad)
    core = core_reference
    assert result.best_parameters[0] == pytest.approx(core.best_parameters["shape"], abs=1e-12)
    assert (result.best_radius_lower, result.best_radius_upper) == (core.best_radius, core.best_radius_upper)
    assert result.mean_parameters[0] == pytest.approx(core.mean_parameters["shape"], abs=1e-12)
    # the held-out validation (MinRad goals too): the core's numbers, the closed form's radii
    v = core.validation
    assert list(result.held_out_labels) == [d.label for d in v.designs] == ["best", "2nd", "3rd", "default"]
    assert (result.held_out_seeds, result.held_out_samples) == (2, 64)
    assert list(result.held_out_parameters) == [d.parameters["shape"] for d in v.designs]
    assert list(result.held_out_lower_mean) == [d.lower.mean for d in v.designs]
    assert list(result.held_out_lower_min) == [d.lower.min for d in v.designs]
    assert list(result.held_out_upper_max) == [d.upper.max for d in v.designs]
    assert list(result.held_out_in_run[:3]) == [d.in_run for d in v.designs[:3]] and math.isnan(result.held_out_in_run[3])
    assert list(result.held_out_optimistic) == [d.optimistic for d in v.designs]
    assert result.held_out_recommended == v.recommended
    assert (result.held_out_improvement, result.held_out_improvement_min, result.held_out_improvement_max) == \
        (v.improvement.mean, v.improvement.min, v.improvement.max)
    for shape, lower in zip(result.held_out_parameters, result.held_out_lower_mean, strict=True):
        assert lower == pytest.approx(min(shape, (2 - shape) / 2), abs=h)
    recommended = result.held_out_parameters[result.held_out_recommended]
    assert result.held_out_improvement == pytest.approx(min(recommended, (2 - recommended) / 2) - 0.5, abs=2 * h)
    assert result.held_out_improvement > 2 * h


def test_an_interrupted_run_resumes_to_the_uninterrupted_answer(client, core_reference):
    first = wait_future(send(client, Optimize.Goal(experiment=EXPERIMENT, max_generations=1, **REQUEST))[1], 150.0)
    assert first.result.success and first.result.generations == 1 and first.result.evaluations == 4
    assert "max_generations" in first.result.message
    run_dir = Path(first.result.report_path).parent
    run_id = run_dir.name  # a goal names a run by its directory's name under the node's output_directory
    # two goals resume it at once: one runs it, the other is refused (one goal per run directory)
    feedback = ([], [])
    goal = Optimize.Goal(resume=run_id, max_generations=10)
    futures = [send(client, goal, feedback=lambda m, k=k: feedback[k].append(m.feedback))[1] for k in (0, 1)]
    results = [wait_future(f, 150.0).result for f in futures]
    k = 0 if results[0].success else 1
    resumed, refused = results[k], results[1 - k]
    assert resumed.success, resumed.message
    assert not refused.success and refused.message.startswith("goal rejected: goal.resume: "), refused.message
    assert "being run by another goal" in refused.message
    assert [f.generation for f in feedback[k]] == [1, 2]  # generation 0 was not run again
    assert resumed.evaluations == 12 and resumed.generations == 3
    core = core_reference
    assert resumed.best_parameters[0] == pytest.approx(core.best_parameters["shape"], abs=1e-12)
    assert (resumed.best_radius_lower, resumed.best_radius_upper) == (core.best_radius, core.best_radius_upper)
    assert resumed.mean_parameters[0] == pytest.approx(core.mean_parameters["shape"], abs=1e-12)
    assert Path(resumed.report_path).parent == run_dir
    for goal, field in ((Optimize.Goal(resume=run_id, method="grid"), "goal.method"),
                        (Optimize.Goal(resume=run_id, seed=4), "goal.seed"),
                        (Optimize.Goal(resume=run_id, experiment="pendulum"), "goal.experiment"),
                        (Optimize.Goal(resume=str(run_dir)), "goal.resume: ")):  # a path, not a run id
        rejected = wait_future(send(client, goal)[1], 30.0).result
        assert not rejected.success and rejected.message.startswith(f"goal rejected: {field}"), rejected.message


def test_candidates_on_spawned_simulators_give_the_pool_s_answer(client, nodes):
    """backend ros: every candidate's MinRad goal runs on simulator_node processes the server
    spawns with that candidate's design; the optimisation's answer is the same as on the
    server's process pool (same seeds, same physics)."""
    server, _ = nodes
    request = dict(experiment=EXPERIMENT, method="grid", resolution=3, popsize=3, samples=4, iterations=3, seed=2,
                   validate_top=0)  # the candidates' goals only
    on_pool = wait_future(send(client, Optimize.Goal(**request))[1], 150.0).result
    spawned_before = server.stderr_path.read_text().count("spawned simulator_node processes")
    on_ros = wait_future(send(client, Optimize.Goal(backend="ros", **request))[1], 300.0).result
    assert on_pool.success and on_ros.success, (on_pool.message, on_ros.message)
    spawned = server.stderr_path.read_text().count("spawned simulator_node processes") - spawned_before
    assert spawned == on_ros.evaluations == 3, f"{spawned} MinRad goals on spawned simulators, 3 candidates"
    assert list(on_ros.best_parameters) == list(on_pool.best_parameters)
    assert (on_ros.best_radius_lower, on_ros.best_radius_upper) == (on_pool.best_radius_lower,
                                                                    on_pool.best_radius_upper)
    assert list(on_ros.history_best) == list(on_pool.history_best)


def test_cancel_cancels_every_minrad_goal(client, nodes):
    server, _ = nodes
    statuses, lock = client.minrad_statuses
    # candidates large enough to still run when cancelled: 4 MinRad goals in flight
    goal = Optimize.Goal(experiment=EXPERIMENT, method="cmaes", budget=8, samples=3000, iterations=30, seed=1)
    time.sleep(0.5)  # statuses of earlier tests' goals arrive first (transient local)
    with lock:
        earlier = set(statuses)
    handle, future = send(client, goal)

    running = (GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING, GoalStatus.STATUS_CANCELING)

    def mine():  # goals first seen running after ours was sent (earlier tests' arrive finished)
        with lock:
            return {k: v for k, v in statuses.items()
                    if k not in earlier and client.minrad_first_seen.get(k) in running}

    def executing():
        return sum(s == GoalStatus.STATUS_EXECUTING for s in mine().values())

    assert wait_for(lambda: executing() >= 4, 60.0), f"MinRad goals not all running: {statuses}"
    workers = children_of(server.pid)
    # the goals would run for many minutes: answers within generous bounds mean a cancel
    wait_future(handle.cancel_goal_async(), 30.0)
    response = wait_future(future, 60.0)
    assert response.status == GoalStatus.STATUS_CANCELED
    assert response.result.cancelled and not response.result.success
    assert response.result.evaluations == 0  # the generation in progress is discarded

    def all_canceled():
        goals = mine()
        return len(goals) == 4 and all(s == GoalStatus.STATUS_CANCELED for s in goals.values())

    assert wait_for(all_canceled, 30.0), f"MinRad goals left: {mine()}"
    assert go_idle(workers), "minrad workers still busy 30 s after the optimisation was cancelled"


@pytest.mark.parametrize("goal, field", [
    (Optimize.Goal(experiment="no_such_experiment"), "goal.experiment"),
    (Optimize.Goal(experiment=EXPERIMENT, method="simplex"), "goal.method"),
    (Optimize.Goal(experiment=EXPERIMENT, budget=0), "goal.budget"),
    (Optimize.Goal(experiment=EXPERIMENT, method="cmaes", budget=2), "goal.budget"),
    (Optimize.Goal(experiment=EXPERIMENT, method="grid", resolution=0), "goal.resolution"),
    (Optimize.Goal(experiment=EXPERIMENT, sigma0=2.0), "goal.sigma0"),
    (Optimize.Goal(experiment=EXPERIMENT, samples=0), "goal.samples"),
    (Optimize.Goal(experiment=EXPERIMENT, seed=-5), "goal.seed"),
    (Optimize.Goal(experiment=EXPERIMENT, popsize=1), "goal.popsize"),
    (Optimize.Goal(experiment=EXPERIMENT, max_generations=0), "goal.max_generations"),
    (Optimize.Goal(experiment=EXPERIMENT, max_time=0.0), "goal.max_time"),
    (Optimize.Goal(experiment=EXPERIMENT, max_time=float("inf")), "goal.max_time"),
    (Optimize.Goal(resume="/nonexistent/run"), "goal.resume"),
    (Optimize.Goal(experiment=EXPERIMENT, backend="gazebo"), "goal.backend"),
    (Optimize.Goal(experiment=EXPERIMENT, validate_seeds=0), "goal.validate_seeds"),
])
def test_invalid_goal_is_rejected_with_its_reason(client, goal, field):
    _, future = send(client, goal)
    response = wait_future(future, 30.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert not response.result.success
    assert response.result.message.startswith("goal rejected: ")
    assert field in response.result.message
    assert response.result.evaluations == 0


def test_candidate_goals_name_an_experiment_the_server_loads_as_it_was(tmp_path):
    """A run's MinRad goals name its experiment by name, or by file; a run made with
    overrides the goals cannot carry is refused, naming goal.resume."""
    import yaml

    from robustness_ros.core.model.experiment import load_experiment
    from robustness_ros.core.model.options import RequestError
    from robustness_ros.nodes.optimize_messages import experiment_reference

    assert experiment_reference(load_experiment(EXPERIMENT)) == EXPERIMENT
    doc = yaml.safe_load(load_experiment(EXPERIMENT).to_yaml())
    doc["minrad"]["samples"] = 5  # same name, a different document: only the file gives it
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(doc))
    assert experiment_reference(load_experiment(path)) == str(path)
    with pytest.raises(RequestError, match="^resume: .*overrides"):
        experiment_reference(load_experiment(EXPERIMENT, {"minrad.samples": 7}))


def test_a_run_over_several_experiments_is_not_resumed_over_ros(client, tmp_path):
    """The candidates' MinRad goals carry one experiment: a run scored over two (made by the
    core, in the node's output directory) is refused naming goal.resume."""
    import yaml

    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.model.experiment import load_experiment
    from robustness_ros.core.optimize.run import optimize_experiment

    small = dict(method="grid", resolution=2, samples=2, iterations=2, validate_top=0)
    probe = wait_future(send(client, Optimize.Goal(experiment=EXPERIMENT, **small))[1], 60.0).result
    assert probe.success, probe.message
    runs = Path(probe.report_path).parent.parent
    doc = load_experiment(EXPERIMENT).raw
    doc["name"] = "ellipsoid_wide"
    doc["disturbances"][0].update(lower=-2.0, upper=2.0)
    wide = tmp_path / "wide.yaml"
    wide.write_text(yaml.safe_dump(doc))
    with SerialPool() as pool:
        optimize_experiment(EXPERIMENT, pool, out=runs / "two-experiments", also=[str(wide)], log_mode="off",
                            report=False, max_generations=1, **{**small, "resolution": 3, "popsize": 2})
    refused = wait_future(send(client, Optimize.Goal(resume="two-experiments", max_generations=5))[1], 30.0).result
    assert not refused.success and refused.message.startswith("goal rejected: goal.resume: a run scored over "
                                                              "several experiments"), refused.message
