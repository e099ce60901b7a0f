"""Soak test of the minrad server: rounds of concurrent MinRad goals over loopback DDS.

Checks, round after round, that every goal ends SUCCEEDED with the core's answer for the
same request and seed, that the server keeps exactly ``workers`` worker processes (none
leak, none die), and that memory stays flat (RSS of the server and of its workers, sampled
after every round). Bounded: ``--rounds`` x ``--goals`` goals and ``--max-time`` seconds,
then it stops by itself; DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
a ROS_DOMAIN_ID of its own).

    ./run.sh -- python bench/soak_minrad_server.py --quick          # 3 rounds x 8 goals
    ./run.sh -- python bench/soak_minrad_server.py --rounds 20 --goals 16
    ./run.sh -- python bench/soak_minrad_server.py --quick --json   # figures as JSON (for tests)
    ./run.sh -- python bench/soak_minrad_server.py --result-timeout 2   # results dropped after 2 s

Exit status 0 when every check passed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SERVER = "robustness_ros.nodes.minrad_server"
EXPERIMENTS = ("analytic_ball", "ellipsoid")  # instant closed form, and a real ODE system
RSS_GROWTH_LIMIT_MB = 25.0  # after the warm-up round


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def workers_of(pid: int) -> list[int]:
    """Live child processes of ``pid`` except the multiprocessing resource tracker."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z" and b"resource_tracker" not in cmdline:
            out.append(int(entry.name))
    return out


def request(i: int, samples: int, iterations: int) -> dict:
    return {"experiment": EXPERIMENTS[i % len(EXPERIMENTS)], "samples": samples, "iterations": iterations,
            "seed": 100 + i}


def core_answer(req: dict) -> tuple:
    """The core's result for the same request (serial, no ROS)."""
    from robustness_ros.core.evaluation import SerialPool
    from robustness_ros.core.minrad.run import MinRadRun

    with SerialPool() as pool:
        r = MinRadRun.from_request(req["experiment"], log_mode="off", samples=req["samples"],
                                   iterations=req["iterations"], seed=req["seed"]).execute(pool)
    return r.radius, r.radius_upper, r.simulations


def send_round(action, MinRad, requests: list[dict], deadline: float) -> list:
    """Send every request at once; return the result responses (None: no answer by ``deadline``)."""
    done = threading.Semaphore(0)
    responses: list = [None] * len(requests)

    def on_result(future, i):
        responses[i] = future.result()
        done.release()

    def on_goal(future, i):
        handle = future.result()
        if not handle.accepted:
            done.release()
            return
        handle.get_result_async().add_done_callback(lambda f: on_result(f, i))

    for i, req in enumerate(requests):
        goal = MinRad.Goal(experiment=req["experiment"], samples=req["samples"], iterations=req["iterations"],
                           seed=req["seed"], log_mode="off")
        action.send_goal_async(goal).add_done_callback(lambda f, i=i: on_goal(f, i))
    for _ in requests:
        if not done.acquire(timeout=max(1.0, deadline - time.monotonic())):
            break
    return responses


def soak(rounds: int, goals: int, workers: int, samples: int, iterations: int, max_time: float, log=print,
         result_timeout: int | None = None) -> dict:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    import rclpy
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile

    from robustness_interfaces.action import MinRad

    requests = [request(i, samples, iterations) for i in range(goals)]
    t0 = time.monotonic()
    expected = [core_answer(r) for r in requests]
    log(f"core answers for {goals} requests in {time.monotonic() - t0:.1f} s "
        f"(experiments {', '.join(EXPERIMENTS)}, {samples} samples x {iterations} iterations)")
    params = ["-p", f"workers:={workers}"] + (["-p", f"result_timeout:={result_timeout}"] if result_timeout else [])
    server = subprocess.Popen([sys.executable, "-m", SERVER, "--ros-args", *params],
                              cwd=ROOT, env=dict(os.environ),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stderr_lines: list[str] = []
    threading.Thread(target=lambda: stderr_lines.extend(server.stderr), daemon=True).start()
    rclpy.init()
    node = Node("soak_client")
    queue = QoSProfile(depth=256)  # the default 10 drops responses to a burst of more goals
    action = ActionClient(node, MinRad, "minrad", goal_service_qos_profile=queue, result_service_qos_profile=queue,
                          cancel_service_qos_profile=queue)
    executor = MultiThreadedExecutor()
    executor.add_node(node)
    spin = threading.Thread(target=executor.spin)
    spin.start()
    report = {"rounds": [], "goals_per_round": goals, "workers": workers, "ok": False}
    deadline = time.monotonic() + max_time
    try:
        if not action.wait_for_server(timeout_sec=30.0):
            raise RuntimeError("minrad server not discovered over DDS; its stderr:\n" + "".join(stderr_lines[-20:]))
        log(f"{'round':>5} {'goals':>5} {'correct':>7} {'wall s':>7} {'goals/s':>7} {'server MB':>9} "
            f"{'workers MB':>10} {'workers':>7}")
        for k in range(rounds):
            if time.monotonic() > deadline:
                log(f"stopping after {k} rounds: --max-time reached")
                break
            start = time.monotonic()
            responses = send_round(action, MinRad, requests, deadline)
            wall = time.monotonic() - start
            correct = sum(
                1 for resp, want in zip(responses, expected, strict=True)
                if resp is not None and resp.status == GoalStatus.STATUS_SUCCEEDED
                and (resp.result.radius_lower, resp.result.radius_upper, resp.result.simulations) == want)
            pids = workers_of(server.pid)
            row = {"round": k, "goals": goals, "correct": correct, "wall": wall,
                   "server_rss_mb": rss_mb(server.pid), "workers_rss_mb": sum(rss_mb(p) for p in pids),
                   "worker_count": len(pids), "worker_pids": sorted(pids)}
            report["rounds"].append(row)
            log(f"{k:>5} {goals:>5} {correct:>7} {wall:>7.2f} {goals / wall:>7.2f} {row['server_rss_mb']:>9.1f} "
                f"{row['workers_rss_mb']:>10.1f} {len(pids):>7}")
            if server.poll() is not None:
                log("the server died")
                break
    finally:
        action.destroy()
        executor.shutdown()
        spin.join(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown()
        if server.poll() is None:
            server.send_signal(signal.SIGINT)
            try:
                server.wait(timeout=30)
            except subprocess.TimeoutExpired:
                server.kill()
                server.wait()
    rows = report["rounds"]
    report["server_exit"] = server.returncode
    report["traceback_in_server_log"] = any("Traceback" in line for line in stderr_lines)
    if rows:
        base = rows[1] if len(rows) > 1 else rows[0]  # round 0 warms up (imports, first systems)
        last = rows[-1]
        report["rss_growth_mb"] = (last["server_rss_mb"] + last["workers_rss_mb"]
                                   - base["server_rss_mb"] - base["workers_rss_mb"])
        report["all_correct"] = all(r["correct"] == r["goals"] for r in rows)
        report["workers_constant"] = all(r["worker_count"] == workers for r in rows) and \
            len({tuple(r["worker_pids"]) for r in rows}) == 1
        report["ok"] = (report["all_correct"] and report["workers_constant"] and report["server_exit"] == 0
                        and not report["traceback_in_server_log"]
                        and report["rss_growth_mb"] < RSS_GROWTH_LIMIT_MB and len(rows) == rounds)
        log(f"all goals correct: {report['all_correct']}; workers constant ({workers}, same pids): "
            f"{report['workers_constant']}; RSS growth after warm-up: {report['rss_growth_mb']:+.1f} MB "
            f"(limit {RSS_GROWTH_LIMIT_MB:g}); server exit {report['server_exit']}; "
            f"traceback in server log: {report['traceback_in_server_log']}")
    return report


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="3 rounds x 8 goals (the test suite's bounded variant)")
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--goals", type=int, default=16, help="concurrent goals per round")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--iterations", type=int, default=6)
    p.add_argument("--max-time", type=float, default=None,
                   help="stop after this many seconds (default 600, 90 with --quick)")
    p.add_argument("--result-timeout", type=int, help="the server's result_timeout in s (default: its 900)")
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout (tables go to stderr)")
    args = p.parse_args(argv)
    if args.quick:
        args.rounds, args.goals = 3, 8
    if args.max_time is None:
        args.max_time = 90.0 if args.quick else 600.0
    if min(args.rounds, args.goals, args.workers, args.samples, args.iterations) < 1 or not args.max_time > 0:
        p.error("--rounds, --goals, --workers, --samples, --iterations and --max-time must be positive")

    def log(msg):
        print(msg, file=sys.stderr if args.json else sys.stdout, flush=True)

    report = soak(args.rounds, args.goals, args.workers, args.samples, args.iterations, args.max_time, log,
                  args.result_timeout)
    if args.json:
        print(json.dumps(report))
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
