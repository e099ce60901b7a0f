"""Goals are untrusted input (docs/security.md), over real DDS against a real minrad_server and
optimizer_node with their default policy and small limits: a tampered or foreign run directory
(a crafted pickle that would run a shell command, a ``search_file`` outside the directory, a
symlink out, another path) is refused naming goal.resume and nothing of it runs (its marker
files never appear); experiment files outside the allowed directories are refused without a
word of their content; a custom system type is refused before it is imported; over-limit
goals and more concurrent goals than allowed are refused naming the field. Then random goals:
no node dies, nothing outside the allowed directories is opened (inotify sees every open by
any process), and no work is left running."""

from __future__ import annotations

import ctypes
import json
import os
import select
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml
from action_msgs.msg import GoalStatus, GoalStatusArray
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from robustness_interfaces.action import MinRad, Optimize

from .nodes import ROOT, go_idle, goal_client, node_process, pool_workers, send, wait_for, wait_future

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]

SECRET = "s3cr3t-of-a-file-outside"
MINRAD_LIMITS = {"samples": 8, "iterations": 4, "refine_budget": 64, "verify_samples": 32}
OPTIMIZE_LIMITS = {"samples": 8, "iterations": 4, "budget": 8, "popsize": 4, "max_generations": 4}
SERVER_GOALS = 4  # the minrad server's limits.concurrent_goals (the optimizer's is 1)
MARKERS = ("pwned", "imported")  # what the payloads would create
ENDLESS = "10**10**10"  # a pycma option string its evaluation never finishes


class OpenWatch:
    """Every open or read of a file in ``directories`` by any process (Linux inotify)."""

    IN_ACCESS, IN_OPEN = 0x1, 0x20

    def __init__(self, *directories: Path):
        self.libc = ctypes.CDLL(None, use_errno=True)
        self.fd = self.libc.inotify_init1(os.O_NONBLOCK)
        assert self.fd >= 0, ctypes.get_errno()
        self.names = {self.libc.inotify_add_watch(self.fd, str(d).encode(), self.IN_ACCESS | self.IN_OPEN): d
                      for d in directories}
        assert all(wd >= 0 for wd in self.names)

    def events(self) -> list[str]:
        out = []
        while select.select([self.fd], [], [], 0.2)[0]:
            data = os.read(self.fd, 65536)
            offset = 0
            while offset < len(data):
                wd, _mask, _cookie, length = struct.unpack_from("iIII", data, offset)
                name = data[offset + 16:offset + 16 + length].rstrip(b"\0").decode()
                out.append(str(self.names[wd] / name))
                offset += 16 + length
        return out

    def close(self):
        os.close(self.fd)


def core_run(out: Path, **fields) -> dict:
    """A real 1-generation run of analytic_ball made by the core (as the user's CLI would); its checkpoint."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.optimize.run import optimize_experiment

    with SerialPool() as pool:
        optimize_experiment("analytic_ball", pool, out=out, method="cmaes", budget=8, popsize=4, samples=4,
                            iterations=3, seed=1, log_mode="off", max_generations=1, report=False, **fields)
    return json.loads((out / "checkpoint.json").read_text())


def live(code: str, marker: Path, env=None) -> None:
    """Run ``code`` in a fresh interpreter and check it creates ``marker`` (the payload is real), then remove it."""
    subprocess.run([sys.executable, "-c", code], check=True, env={**os.environ, **(env or {})}, cwd=ROOT,
                   capture_output=True, timeout=120)
    assert marker.exists(), f"the payload did not create {marker}: not a real test"
    marker.unlink()


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The files a hostile peer points goals at, the nodes, and the watch on the outside directories."""
    import rclpy
    from rclpy.context import Context

    tmp = tmp_path_factory.mktemp("untrusted").resolve()
    allowed, outside, runs, modules, marks = (tmp / n for n in ("allowed", "outside", "runs", "modules", "marks"))
    for d in (allowed, outside, runs, modules, marks):
        d.mkdir()
    ball = yaml.safe_load((ROOT / "config" / "analytic_ball.yaml").read_text())
    files = {"ball": allowed / "ball.yaml", "slow": allowed / "slow.yaml", "custom": allowed / "custom.yaml",
             "broken_inside": allowed / "broken.yaml", "escape": allowed / "escape.yaml",
             "secret": outside / "secret.yaml", "broken": outside / "broken.yaml"}
    files["ball"].write_text(yaml.safe_dump(ball))
    slow = {**ball, "name": "slow_ball", "system": {**ball["system"], "settings": {
        **ball["system"]["settings"], "sleep": 0.2, "batch": False}}}
    files["slow"].write_text(yaml.safe_dump(slow))
    (modules / "marker_system.py").write_text(f"from pathlib import Path\nPath({str(marks / 'imported')!r}).touch()\n"
                                              "class Sys:\n    pass\n")
    files["custom"].write_text(yaml.safe_dump({**ball, "system": {**ball["system"], "type": "marker_system:Sys"}}))
    files["broken_inside"].write_text(yaml.safe_dump({**ball, "system": {**ball["system"], "dt": "inside-value"}}))
    files["secret"].write_text(yaml.safe_dump({**ball, "description": SECRET}))
    files["broken"].write_text(yaml.safe_dump({**ball, "system": {**ball["system"], "dt": SECRET}}))
    files["escape"].symlink_to(files["secret"])

    # run directories: a real one of this user (resumable), and tampered or foreign ones
    env = {"PYTHONPATH": os.pathsep.join([str(modules), os.environ.get("PYTHONPATH", "")])}
    doc = core_run(runs / "own")
    core_run(outside / "run")
    payload = f"import os\nclass P:\n    def __reduce__(self):\n        return os.system, ('touch {marks / 'pwned'}',)\n"
    evil = outside / "evil.pkl"
    subprocess.run([sys.executable, "-c", payload + f"import pickle; open({str(evil)!r}, 'wb').write("
                    "pickle.dumps({'generations': 1, 'search': P()}))"], check=True, timeout=60)
    live(f"import pickle; pickle.load(open({str(evil)!r}, 'rb'))", marks / "pwned")
    live("import marker_system", marks / "imported", env)
    evaluated = subprocess.run([sys.executable, "-c", "from cma.options_parameters import safe_str\n"
                                "from robustness_ros.core.optimize.search import CmaesSearch; import numpy as np\n"
                                f"safe_str({ENDLESS!r})  # pycma's filter lets it through\n"
                                "print(CmaesSearch(np.array([0.5, 0.5]), 0.3, 1, options={'popsize': '2*3'}).popsize)"],
                               check=True, capture_output=True, text=True, timeout=120)
    assert evaluated.stdout.strip() == "6", "pycma does not evaluate option strings: not a real test"
    tampered = {"tampered": {**doc, "format": 1, "search_file": "search-00001.pkl"},  # the pickle beside it
                "escaping": {**doc, "format": 1, "search_file": "../../outside/evil.pkl"},
                "custom": {**doc, "settings": {**doc["settings"], "experiment_raw": {
                    **doc["settings"]["experiment_raw"], "system": {"type": "marker_system:Sys"}}}},
                "evaluated": {**doc, "settings": {**doc["settings"], "cma_options": {"popsize": ENDLESS}}}}
    for name, content in tampered.items():
        (runs / name).mkdir()
        (runs / name / "checkpoint.json").write_text(json.dumps(content))
    (runs / "tampered" / "search-00001.pkl").write_bytes(evil.read_bytes())
    (runs / "outlink").symlink_to(outside / "run", target_is_directory=True)

    watch = OpenWatch(outside, outside / "run")
    limits = [f"limits.{k}:={v}" for k, v in MINRAD_LIMITS.items()]
    common = [f"experiment_directories:=['{allowed}']", "log_mode:='off'"]
    with node_process("robustness_ros.nodes.minrad_server", "workers:=1", f"log_directory:={tmp / 'logs'}",
                      f"limits.concurrent_goals:={SERVER_GOALS}", *common, *limits, env=env,
                      stderr_path=tmp / "server.err") as server, \
            node_process("robustness_ros.nodes.optimizer_node", f"output_directory:={runs}",
                         "limits.concurrent_goals:=1", *common,
                         *[f"limits.{k}:={v}" for k, v in OPTIMIZE_LIMITS.items()], env=env,
                         stderr_path=tmp / "optimizer.err") as optimizer:
        context = Context()
        rclpy.init(context=context)
        try:
            with goal_client(context, MinRad, "minrad", "test_untrusted_minrad") as minrad, \
                    goal_client(context, Optimize, "optimize", "test_untrusted_optimize") as optimize:
                yield {"tmp": tmp, "files": files, "runs": runs, "outside": outside, "marks": marks, "watch": watch,
                       "server": server, "optimizer": optimizer, "minrad": minrad, "optimize": optimize,
                       "context": context}
        finally:
            rclpy.shutdown(context=context)
            watch.close()
    for name in ("server", "optimizer"):
        err = (tmp / f"{name}.err").read_text()
        assert "Traceback" not in err, err[-3000:]


def run(world, kind: str, timeout: float = 120.0, **fields):
    """Send one goal (``kind`` minrad or optimize) and return its response (status and result)."""
    action_type = MinRad if kind == "minrad" else Optimize
    response = wait_future(send(world[kind], action_type.Goal(**fields))[1], timeout)
    assert world["server"].poll() is None and world["optimizer"].poll() is None, "a node died"
    return response


def refused(response, prefix: str) -> str:
    assert response.status == GoalStatus.STATUS_ABORTED, (response.status, response.result.message)
    message = response.result.message
    assert not response.result.success and message.startswith(f"goal rejected: {prefix}"), message
    assert SECRET not in message
    return message


def no_marker(world) -> None:
    made = [m for m in MARKERS if (world["marks"] / m).exists()]
    assert not made, f"a payload ran: {made}"


def test_a_tampered_or_foreign_run_directory_is_refused_and_nothing_of_it_runs(world):
    runs, outside = world["runs"], world["outside"]
    for resume in ("tampered", "escaping", "custom", "evaluated", "outlink", str(outside / "run"), str(runs / "own"),
                   "../outside/run", "..", "no_such_run"):
        refused(run(world, "optimize", resume=resume, max_generations=2), "goal.resume: ")
    no_marker(world)
    # the user's own run, named by its id, resumes
    resumed = run(world, "optimize", resume="own", max_generations=2)
    assert resumed.status == GoalStatus.STATUS_SUCCEEDED, resumed.result.message
    assert resumed.result.generations == 2 and resumed.result.evaluations == 8
    assert Path(resumed.result.report_path).parent == runs / "own"
    assert world["watch"].events() == []


def test_experiment_files_outside_the_allowed_directories_are_refused(world):
    files, allowed = world["files"], world["files"]["ball"].parent
    outside_refs = [str(files["secret"]), str(allowed / ".." / "outside" / "secret.yaml"), str(files["escape"]),
                    str(files["broken"]), str(world["outside"] / "missing.yaml")]
    for reference in outside_refs:
        refused(run(world, "minrad", experiment=reference, samples=4, iterations=2), "goal.experiment: ")
        refused(run(world, "optimize", experiment=reference, budget=4, samples=4, iterations=2), "goal.experiment: ")
    assert world["watch"].events() == []
    # inside: loaded (a broken file's error may quote it: it is the operator's own)
    ok = run(world, "minrad", experiment=str(files["ball"]), samples=4, iterations=2, seed=1)
    assert ok.status == GoalStatus.STATUS_SUCCEEDED, ok.result.message
    assert "inside-value" in refused(run(world, "minrad", experiment=str(files["broken_inside"])), "goal.experiment: ")


def test_a_custom_system_type_is_refused_by_default(world):
    for kind, fields in (("minrad", {"samples": 4, "iterations": 2}), ("optimize", {"budget": 4})):
        message = refused(run(world, kind, experiment=str(world["files"]["custom"]), **fields), "goal.experiment: ")
        assert "system.type: 'marker_system:Sys': custom system types" in message
        assert "allow_custom_systems" in message
    no_marker(world)


@pytest.mark.parametrize("kind, fields, field", [
    ("minrad", {"samples": 9}, "samples"),
    ("minrad", {"samples": 4, "iterations": 5}, "iterations"),
    ("minrad", {"samples": 4, "iterations": 2, "refine_budget": 65}, "refine_budget"),
    ("minrad", {"samples": 4, "iterations": 2, "verify_samples": 33}, "verify_samples"),
    ("minrad", {}, "samples"),  # the experiment's default (16) counts too
    ("optimize", {"budget": 9, "popsize": 4, "samples": 4, "iterations": 2}, "budget"),
    ("optimize", {"budget": 8, "popsize": 5, "samples": 4, "iterations": 2}, "popsize"),
    ("optimize", {"budget": 8, "method": "grid", "resolution": 8, "samples": 4, "iterations": 2}, "popsize"),
    ("optimize", {"budget": 8, "max_generations": 5, "samples": 4, "iterations": 2}, "max_generations"),
    ("optimize", {"budget": 8, "samples": 9, "iterations": 2}, "samples"),
    ("optimize", {"budget": 8, "samples": 4, "iterations": 5}, "iterations"),
])
def test_over_limit_goals_are_refused_naming_the_field(world, kind, fields, field):
    largest = (MINRAD_LIMITS if kind == "minrad" else OPTIMIZE_LIMITS)[field]
    message = refused(run(world, kind, experiment="analytic_ball", **fields), f"goal.{field}: ")
    assert f"is more than this node allows (its parameter limits.{field} = {largest})" in message


def test_goals_at_the_limits_run(world):
    done = run(world, "minrad", experiment="analytic_ball", samples=8, iterations=4, refine_budget=64,
               verify_samples=32, seed=2)
    assert done.status == GoalStatus.STATUS_SUCCEEDED, done.result.message
    done = run(world, "optimize", experiment="analytic_ball", budget=8, popsize=4, max_generations=4, samples=2,
               iterations=2, seed=2)
    assert done.status == GoalStatus.STATUS_SUCCEEDED, done.result.message
    assert done.result.evaluations == 8


def test_more_concurrent_goals_than_allowed_are_refused(world):
    slow = str(world["files"]["slow"])

    def started(err: Path, what: str) -> int:  # the nodes log each goal they run as it starts
        return err.read_text().count(what)

    server_err, what = world["tmp"] / "server.err", "MinRad goal: slow_ball"
    before = started(server_err, what)
    running = [send(world["minrad"], MinRad.Goal(experiment=slow, samples=8, iterations=4, seed=k))
               for k in range(SERVER_GOALS)]  # each runs for seconds (0.2 s trials on one worker)
    assert wait_for(lambda: started(server_err, what) == before + SERVER_GOALS, 60.0), "the slow goals do not run"
    message = refused(run(world, "minrad", experiment="analytic_ball", samples=4, iterations=2),
                      "limits.concurrent_goals: ")
    assert f"runs {SERVER_GOALS} goals already" in message
    for handle, _ in running:
        wait_future(handle.cancel_goal_async(), 30.0)
    assert all(wait_future(f, 60.0).status == GoalStatus.STATUS_CANCELED for _, f in running)
    # the optimizer runs one goal at once: a second one while the first runs is refused
    err, what = world["tmp"] / "optimizer.err", "Optimize goal: slow_ball"
    before = started(err, what)
    handle, future = send(world["optimize"], Optimize.Goal(experiment=slow, budget=8, popsize=4, samples=8,
                                                           iterations=4))
    assert wait_for(lambda: started(err, what) > before, 60.0), "the slow optimisation does not run"
    refused(run(world, "optimize", experiment="analytic_ball", budget=4, samples=4, iterations=2),
            "limits.concurrent_goals: ")
    wait_future(handle.cancel_goal_async(), 30.0)
    assert wait_future(future, 60.0).status == GoalStatus.STATUS_CANCELED
    assert run(world, "minrad", experiment="analytic_ball", samples=4, iterations=2).status == \
        GoalStatus.STATUS_SUCCEEDED  # the slots are free again


MINRAD_FIELDS = {"experiment", "samples", "iterations", "refine_budget", "verify_samples", "strategy", "seed",
                 "max_radius"}
OPTIMIZE_FIELDS = {"experiment", "resume", "method", "budget", "popsize", "resolution", "samples", "iterations",
                   "max_generations", "seed"}


def mostly(valid: list, invalid: st.SearchStrategy, odds: int = 9) -> st.SearchStrategy:
    """A valid value ``odds`` times to one (so goals get past their first field), else ``invalid``."""
    return st.integers(0, odds).flatmap(lambda k: st.sampled_from(valid) if k else invalid)


def ints(*invalid) -> st.SearchStrategy:
    return st.sampled_from(invalid) | st.integers(-2**31, 2**31 - 1)


def random_goals(files, runs) -> st.SearchStrategy:
    allowed = files["ball"].parent
    hostile = st.sampled_from([str(files["secret"]), str(allowed / ".." / "outside" / "secret.yaml"),
                               str(files["escape"]), str(files["broken"]), str(files["custom"]), "", "no_such",
                               "../outside/secret.yaml"]) | st.text(max_size=12)
    experiment = mostly(["analytic_ball", str(files["ball"])], hostile, odds=3)
    minrad = st.fixed_dictionaries({
        "experiment": experiment, "samples": mostly([2, 4, 8], ints(-1, 0, 9)),
        "iterations": mostly([1, 2, 4], ints(-1, 5, 41)), "refine_budget": mostly([-1, 8, 64], ints(0, 65)),
        "verify_samples": mostly([-1, 4, 32], ints(0, 33)), "seed": st.sampled_from([-1, 0, 7]),
        "strategy": mostly(["", "bisection", "critical"], st.just("magic")),
        "max_radius": mostly([-1.0, 0.5, 1.0], st.just(0.0))})
    optimize = st.fixed_dictionaries({
        "experiment": experiment, "method": mostly(["", "cmaes", "grid"], st.just("simplex")),
        "budget": mostly([4], ints(-1, 0, 9)), "popsize": mostly([-1, 2, 4], ints(1, 5)),
        "resolution": mostly([2, 3], ints(-1, 0)), "samples": mostly([2], ints(-1, 9)),
        "iterations": mostly([2], ints(-1, 5)), "max_generations": mostly([-1, 1], ints(0, 5)),
        "seed": st.sampled_from([-1, 3]),
        "resume": mostly([""], st.sampled_from(["tampered", "escaping", "custom", "evaluated", "outlink", "own", "..",
                                                str(runs / "own"), "../outside/run"]) | st.text(max_size=8))})
    # two MinRad goals to one (small) optimisation: an accepted Optimize goal costs a few MinRad goals
    return st.sampled_from(["minrad", "minrad", "optimize"]).flatmap(
        lambda kind: st.tuples(st.just(kind), minrad if kind == "minrad" else optimize))


def active_goals(world) -> dict:
    """Goals either action server lists as not finished, from their status topics."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    node = Node("test_untrusted_status", context=world["context"])
    latest, lock = {}, threading.Lock()
    qos = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    for action in ("minrad", "optimize"):
        def on_status(msg, action=action):
            with lock:
                latest[action] = {bytes(s.goal_info.goal_id.uuid): s.status for s in msg.status_list}
        node.create_subscription(GoalStatusArray, f"/{action}/_action/status", on_status, qos)
    executor = SingleThreadedExecutor(context=world["context"])
    executor.add_node(node)
    try:
        for _ in range(100):
            executor.spin_once(timeout_sec=0.1)
            if len(latest) == 2:
                break
        open_states = (GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING, GoalStatus.STATUS_CANCELING)
        with lock:
            return {a: [s for s in states.values() if s in open_states] for a, states in latest.items()}
    finally:
        executor.shutdown()
        node.destroy_node()


def test_random_goals_neither_crash_a_node_nor_read_outside_nor_leave_work_running(world):
    files, runs = world["files"], world["runs"]
    outcomes = []

    @settings(max_examples=24, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(goal=random_goals(files, runs))
    def one_goal(goal):
        kind, fields = goal
        response = run(world, kind, **fields)
        message = response.result.message
        assert SECRET not in message
        if response.status == GoalStatus.STATUS_SUCCEEDED:
            outcomes.append(f"{kind}: succeeded")
            return
        assert response.status == GoalStatus.STATUS_ABORTED, (response.status, message)
        named = MINRAD_FIELDS if kind == "minrad" else OPTIMIZE_FIELDS
        assert any(message.startswith(f"goal rejected: goal.{f}: ") for f in named), message
        outcomes.append(f"{kind}: {message.split(':')[1]}")

    one_goal()
    print(sorted(outcomes))
    assert any("succeeded" in o for o in outcomes) and any("goal." in o for o in outcomes), outcomes
    no_marker(world)
    assert world["watch"].events() == [], "a file outside the allowed directories was opened"
    assert go_idle(pool_workers(world["server"].pid)), "minrad workers still busy after the last goal"
    assert wait_for(lambda: not any(active_goals(world).values()), 30.0), active_goals(world)
