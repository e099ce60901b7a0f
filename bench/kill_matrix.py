"""The kill matrix: each process of a running goal killed with SIGINT, SIGTERM and SIGKILL.

Rows (what is killed mid-goal):

- ``client``: ``robustness send minrad`` (SIGINT as Ctrl-C sends it, to its process group);
- ``server``: ``minrad_server`` (SIGINT to its process group, as Ctrl-C in its terminal);
- ``worker``: one of the server's pool worker processes;
- ``simulator``: one of the ``simulator_node`` processes the server spawned for a ros-backend goal;
- ``log writer``: ``robustness minrad`` writing its log without ROS (SIGINT to its group).

Each is killed :data:`RUNNING` s into the goal.

For every cell it prints the goal's outcome (as the client, the server's goal status or the CLI
reports it), whether the run's log reads back with rosbags (an independent reader; a SIGKILLed
writer's log after ``robustness recover``) holding at least the trials reported before the kill,
and whether any process of the cell is left once the survivors were stopped (a left-over
process is a failure: workers and spawned simulators must end with their server). A SIGKILLed
log writer loses the chunk in progress (it is written through every ``flush_interval``, 2 s),
so its log must hold the trials reported :data:`FLUSHED` s before the kill. Exit status
0 when every cell is clean. DDS stays on this machine (LOCALHOST, a domain of its own).

    ./run.sh -- python bench/kill_matrix.py                 # the 15 cells, a markdown table
    ./run.sh -- python bench/kill_matrix.py --rows server   # one row
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from test.ros.nodes import alive, children_of  # noqa: E402  (the tests' /proc helpers)

SIGNALS = ("SIGINT", "SIGTERM", "SIGKILL")
ROWS = ("client", "server", "worker", "simulator", "log writer")
GOAL = ["pendulum", "--samples", "400", "--iterations", "12", "--seed", "1", "--log-mode", "all"]  # ~15 s
CLI = [sys.executable, "-m", "robustness_ros.cli"]
FLUSHED = 3.0  # s before a SIGKILL whose trials a log must hold (RunLog's flush_interval is 2 s)
RUNNING = 4.0  # s the goal runs after its first feedback (or its log's creation) before the kill


class Proc:
    """A subprocess in a session of its own, its stdout and stderr lines collected."""

    def __init__(self, args, cwd=ROOT):
        self.proc = subprocess.Popen(args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        self.out: list[str] = []
        self.err: list[str] = []
        self.out_times: list[float] = []  # when each stdout line came
        for stream, lines in ((self.proc.stdout, self.out), (self.proc.stderr, self.err)):
            threading.Thread(target=self._read, args=(stream, lines), daemon=True).start()

    def _read(self, stream, lines):
        for line in stream:
            if lines is self.out:
                self.out_times.append(time.monotonic())
            lines.append(line.rstrip("\n"))

    @property
    def pid(self) -> int:
        return self.proc.pid

    def kill_with(self, sig: str, group: bool = False) -> None:
        (os.killpg if group else os.kill)(self.pid, getattr(signal, sig))

    def wait(self, timeout: float) -> int | None:
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            if self.wait(20.0) is None:
                self.proc.kill()
                self.proc.wait()


def wait_for(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        kids = children_of(todo.pop())
        out += kids
        todo += kids
    return out


def simulations_reported(proc: Proc, until: float) -> int:
    """The simulation count of the last feedback line ``proc`` printed before ``until`` (0: none)."""
    counts = [int(m.group(1)) for t, line in zip(proc.out_times, list(proc.out), strict=False) if t <= until
              for m in [re.search(r"simulations (\d+)", line)] if m]
    return counts[-1] if counts else 0


def read_log(directory: Path) -> tuple[str, int]:
    """(how the log read back, its trial count) for the one log in ``directory``."""
    logs = sorted(p for p in directory.glob("*.mcap") if not p.name.endswith(".recovered.mcap"))
    if len(logs) != 1:
        return f"{len(logs)} logs", 0
    path, how = logs[0], "read"
    try:
        return how, trials_in(path)
    except Exception:  # noqa: BLE001 - a torn file: recover it, then read that
        done = subprocess.run([*CLI, "recover", str(path)], cwd=ROOT, capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            return f"unreadable ({done.stderr.strip()})", 0
        return "read after recover", trials_in(path.with_suffix(".recovered.mcap"))


def trials_in(path: Path) -> int:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic == "/trial"]
        return sum(1 for _ in reader.messages(connections=connections))


def run_cell(row: str, sig: str, tmp: Path) -> dict:
    logs = tmp / "logs"
    started: list[Proc] = []
    server = client = None
    try:
        if row == "log writer":
            client = Proc([*CLI, "minrad", *GOAL, "--workers", "2", "--log-dir", str(logs)])
            started.append(client)
            ready = wait_for(lambda: list(logs.glob("*.mcap")), 120.0)  # its progress bar has no lines to wait for
        else:
            server = Proc([sys.executable, "-m", "robustness_ros.nodes.minrad_server", "--ros-args", "-p", "workers:=2",
                           "-p", f"log_directory:={logs}"])
            started.append(server)
            client = Proc([*CLI, "send", "minrad", *GOAL, *(["--backend", "ros"] if row == "simulator" else [])])
            started.append(client)
            ready = wait_for(lambda: any(line.startswith("[feedback]") for line in client.out), 180.0)
        if not ready:
            return {"outcome": "the goal never ran", "log": "-", "left": "-", "clean": False}
        time.sleep(RUNNING)
        if client.proc.poll() is not None:
            return {"outcome": "the goal ended before the kill", "log": "-", "left": "-", "clean": False}
        family = {p for s in started for p in [s.pid, *descendants(s.pid)]}
        writer_killed = sig == "SIGKILL" and row in ("server", "log writer")
        before = simulations_reported(client, time.monotonic() - (FLUSHED if writer_killed else 0.0))
        victim = {"client": client, "server": server, "log writer": client}.get(row)
        if victim is not None:
            victim.kill_with(sig, group=sig == "SIGINT")
        else:
            kind = b"simulator_node" if row == "simulator" else b"spawn_main"
            pids = [p for p in descendants(server.pid) if kind in Path(f"/proc/{p}/cmdline").read_bytes()]
            if not pids:
                return {"outcome": f"no {row} process found", "log": "-", "left": "-", "clean": False}
            os.kill(pids[0], getattr(signal, sig))
        killed = time.monotonic()
        outcome, clean = judge(row, sig, client, server, killed)
        for p in started:
            p.stop()
        family |= {p for s in started for p in descendants(s.pid)}
        wait_for(lambda: not any(alive(p) for p in family), 30.0)
        left = [p for p in family if alive(p)]
        how, trials = read_log(logs)
        log_ok = how.startswith("read") and trials >= before
        log = f"{how}: {trials} trials (>= {before} reported)" if log_ok else f"{how}: {trials} trials, {before} reported"
        return {"outcome": outcome, "log": log, "left": ", ".join(map(str, left)) or "none",
                "clean": clean and log_ok and not left}
    finally:
        for p in started:
            if p.proc.poll() is None:
                p.proc.kill()


def judge(row: str, sig: str, client: Proc, server: Proc | None, killed: float) -> tuple[str, bool]:
    """What the kill did to the goal, and whether that is the documented, clean behaviour."""
    if row == "client":
        rc = client.wait(60.0)
        took = time.monotonic() - killed
        if sig == "SIGKILL":  # nobody to cancel it: the goal runs to its end at the server, which goes on serving
            return f"client gone; the goal ran on (server alive: {server.proc.poll() is None})", \
                server.proc.poll() is None
        last = client.out[-1] if client.out else ""
        return f"exit {rc} after {took:.1f} s: {last[:60]}...", rc == 130 and "cancelled (the server acknowledged)" in last
    if row == "server":
        rc = client.wait(60.0)
        took = time.monotonic() - killed
        line = (client.err or client.out or [""])[-1]
        server_rc = server.wait(60.0)
        ok = rc == 1 and took < 10.0 and (server_rc == 0 or sig == "SIGKILL")
        return f"client exit {rc} after {took:.1f} s: {line[:70]}...; server exit {server_rc}", ok
    if row in ("worker", "simulator"):
        rc = client.wait(600.0)
        result = next((line for line in client.out if line.startswith("[result] pendulum")), "no result")
        return f"client exit {rc}: {result[:70]}...", rc == 0 and result != "no result"
    rc = client.wait(60.0)  # the log writer
    expected = {"SIGINT": 130, "SIGTERM": 143, "SIGKILL": -9}[sig]
    return f"exit {rc}", rc == expected


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", nargs="+", choices=ROWS, default=list(ROWS))
    parser.add_argument("--signals", nargs="+", choices=SIGNALS, default=list(SIGNALS))
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(90 + os.getpid() % 10)
    print("| killed | signal | outcome | log | left | clean |\n|---|---|---|---|---|---|", flush=True)
    clean = True
    for row in args.rows:
        for sig in args.signals:
            with tempfile.TemporaryDirectory() as tmp:
                cell = run_cell(row, sig, Path(tmp))
            clean &= cell["clean"]
            print(f"| {row} | {sig} | {cell['outcome']} | {cell['log']} | {cell['left']} | "
                  f"{'yes' if cell['clean'] else 'NO'} |", flush=True)
    return 0 if clean else 1


if __name__ == "__main__":
    raise SystemExit(main())
