"""Starting project nodes as real subprocesses and talking to them from a test node."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def children_of(pid: int) -> list[int]:
    """Direct child process ids of ``pid`` (from /proc), for leak checks."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry.name))
    return out


def pool_workers(pid: int) -> list[int]:
    """A server's pool worker processes: its children but the multiprocessing resource tracker."""
    out = []
    for child in children_of(pid):
        try:
            cmdline = Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:
            continue
        if b"resource_tracker" not in cmdline:
            out.append(child)
    return out


def cpu_ticks(pids) -> int:
    """User + system CPU clock ticks the processes used so far (to tell idle from busy)."""
    total = 0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])
        except OSError:
            pass
    return total


def go_idle(pids, timeout: float = 30.0) -> bool:
    """The processes settle to under 20 % of a core over some one-second window within
    ``timeout`` s: idle once their last trials end, however slowly a busy machine runs them
    (a worker still burning CPU after a cancel never passes)."""
    def one_idle_second() -> bool:
        before = cpu_ticks(pids)
        time.sleep(1.0)
        return cpu_ticks(pids) - before < 20

    return wait_for(one_idle_second, timeout, interval=0.0)


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def stop_process(proc: subprocess.Popen, timeout: float = 20.0) -> None:
    """Stop a node as Ctrl-C does (SIGINT), killing it if it has not exited within ``timeout`` s."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def signal_once_up(args: list[str], ready: str, sig: int, *, after: float = 0.0, timeout: float = 30.0):
    """Start ``args`` (cwd ROOT), wait until a line of its stderr contains ``ready``, let it run
    ``after`` s more, send ``sig`` and wait (bounded) for it to exit; killed if it has not.
    Returns ``(exit code, the rest of its stderr)``; asserts it was still running when signalled."""
    proc = subprocess.Popen(args, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stderr:
            if ready in line:
                break
        time.sleep(after)
        assert proc.poll() is None, f"it ended before it was signalled: {args}"
        proc.send_signal(sig)
        code = proc.wait(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    return code, proc.stderr.read()


def allow_files(*directories, custom_systems: bool = False) -> tuple[str, ...]:
    """Node parameters letting goals load experiment files from ``directories`` (in place of
    the defaults; the package's config/ stays) and, with ``custom_systems``, name
    ``module:Class`` system types: what a test's own experiment files need (docs/security.md)."""
    listed = ", ".join(f"'{Path(d).resolve()}'" for d in directories)
    return (f"experiment_directories:=[{listed}]", *(["allow_custom_systems:=true"] if custom_systems else []))


@contextmanager
def node_process(module: str, *params: str, stderr_path: Path | None = None, remaps: tuple[str, ...] = (),
                 env: dict[str, str] | None = None):
    """Run ``python -m module --ros-args -p ... -r ...`` (``env`` added to this process's
    environment) and stop it with SIGINT afterwards."""
    args = [sys.executable, "-m", module, "--ros-args"]
    for p in params:
        args += ["-p", p]
    for r in remaps:
        args += ["-r", r]
    err = open(stderr_path, "w") if stderr_path else subprocess.DEVNULL  # noqa: SIM115
    proc = subprocess.Popen(args, cwd=ROOT, env={**os.environ, **(env or {})}, stdout=subprocess.DEVNULL, stderr=err)
    try:
        yield proc
    finally:
        stop_process(proc)
        if stderr_path:
            err.close()


class Spinner:
    """Spins an executor in a background (non-daemon) thread; stop() joins it."""

    def __init__(self, executor):
        self.executor = executor
        self.thread = threading.Thread(target=executor.spin)
        self.thread.start()

    def stop(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)


def wait_future(future, timeout: float):
    """Block until an rclpy future (spun elsewhere) is done; returns its result."""
    from robustness_ros.nodes.goals import wait_event

    result = wait_event(future, timeout)
    if result is None:
        raise TimeoutError(f"no answer within {timeout} s")
    return result


@contextmanager
def goal_client(context, action_type, name: str, node_name: str, *, discovery: float = 30.0,
                detail=lambda: ""):
    """A test node with a GoalClient for the action ``name``, spun in the background and
    connected to its server over DDS (``detail()`` is added to the message if it is not)."""
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node

    from robustness_ros.nodes.goals import GoalClient

    node = Node(node_name, context=context)
    action = GoalClient(node, action_type, name)
    spinner = Spinner(MultiThreadedExecutor(context=context))
    spinner.executor.add_node(node)
    try:
        assert action.wait_for_server(timeout_sec=discovery), f"no {name} action server over DDS {detail()}"
        yield action
    finally:  # stop spinning before destroying what the executor waits on
        spinner.stop()
        action.destroy()
        node.destroy_node()


def send(action, goal, feedback=None):
    """Send a goal through a GoalClient (a lost acceptance is adopted, see
    robustness_ros/nodes/goals.py) and assert it was accepted; returns the goal handle and
    the result future."""
    handle = action.send(goal, feedback_callback=feedback, timeout=60.0)
    assert handle.accepted
    return handle, handle.get_result_async()


def wait_for(predicate, timeout: float, interval: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()


def call(client, request, timeout: float, attempt: float = 10.0):
    """Call a service, re-sending when no answer came within ``attempt`` seconds.

    Right after discovery Fast DDS may drop a response ("failed to send response (timeout):
    client will not receive response") because the server has not matched the client's
    response reader yet; the request itself arrived. Use for idempotent services only."""
    deadline = time.monotonic() + timeout
    while True:
        future = client.call_async(request)
        try:
            return wait_future(future, min(attempt, max(0.1, deadline - time.monotonic())))
        except TimeoutError:
            client.remove_pending_request(future)  # given up: no late answer, no error when the node goes
            if time.monotonic() >= deadline:
                raise
