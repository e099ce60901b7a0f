#!/usr/bin/env python3
"""Draw what the minrad server's live view shows, from its topics alone (no viewer needed).

Asks the server to loop the closest failure of its last goal (``live/replay_critical``),
collects one pass of it as it arrives on ``live/tf`` (the trial is announced on ``live/trial``),
and draws the robot at a few instants with matplotlib (robustness_ros.core.analysis.robot_view):
the picture RViz or Foxglove would show, made from the same messages.

    ros2 run robustness_ros minrad_server &
    ros2 action send_goal /minrad robustness_interfaces/action/MinRad "{experiment: laikago_push}"
    python3 examples/live_view_snapshot.py --out live_view.png
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import rclpy
from rclpy.node import Node
from std_srvs.srv import SetBool
from tf2_msgs.msg import TFMessage

from robustness_interfaces.msg import TrialOutcome
from robustness_ros.core.analysis.robot_view import plot_robot
from robustness_ros.core.model.system import Trajectory


def trajectory_from_tf(messages: list[TFMessage]) -> Trajectory:
    """The link frames of consecutive TF messages (one per step, same frames) as a Trajectory."""
    first = messages[0].transforms
    links = [t.child_frame_id for t in first]
    parents = [t.header.frame_id for t in first]
    base = next(i for i, p in enumerate(parents) if p not in links)  # the one whose parent is no link: world
    order = [base] + [i for i in range(len(links)) if i != base]
    values = np.array([[[t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
                         t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                         t.transform.rotation.w] for t in (m.transforms[i] for i in order)] for m in messages])
    stamps = np.array([m.transforms[0].header.stamp.sec + 1e-9 * m.transforms[0].header.stamp.nanosec
                       for m in messages])
    return Trajectory(t=stamps - stamps[0], names=[], position=np.zeros((len(messages), 0)),
                      velocity=np.zeros((len(messages), 0)), links=[links[i] for i in order],
                      link_parents=[parents[i] for i in order], link_transforms=values)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="live_view.png", help="the picture (PNG)")
    parser.add_argument("--namespace", default="", help="the server's namespace, e.g. /robot1")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for a pass")
    args = parser.parse_args()
    prefix = f"{args.namespace.rstrip('/')}/live"
    rclpy.init()
    node = Node("live_view_snapshot")
    trials: list[tuple[float, TrialOutcome]] = []
    frames: list[tuple[float, TFMessage]] = []
    node.create_subscription(TrialOutcome, f"{prefix}/trial", lambda m: trials.append((time.monotonic(), m)), 10)
    node.create_subscription(TFMessage, f"{prefix}/tf", lambda m: frames.append((time.monotonic(), m)), 1000)
    replay = node.create_client(SetBool, f"{prefix}/replay_critical")
    if not replay.wait_for_service(timeout_sec=30.0):
        print(f"no service {prefix}/replay_critical: is a minrad_server running?", file=sys.stderr)
        return 1
    answer = replay.call_async(SetBool.Request(data=True))
    rclpy.spin_until_future_complete(node, answer, timeout_sec=30.0)
    if answer.result() is None or not answer.result().success:
        print(f"the server cannot replay: {answer.result().message if answer.result() else 'no answer'}",
              file=sys.stderr)
        return 1
    print(answer.result().message)
    deadline = time.monotonic() + args.timeout
    while time.monotonic() < deadline and len(trials) < 3:  # a pass is complete once the next one starts
        rclpy.spin_once(node, timeout_sec=0.1)
    stop = replay.call_async(SetBool.Request(data=False))
    rclpy.spin_until_future_complete(node, stop, timeout_sec=10.0)
    if len(trials) < 3:
        print("no complete pass of the trial arrived", file=sys.stderr)
        return 1
    (start, trial), (end, _) = trials[1], trials[2]
    passed = [m for t, m in frames if start <= t < end]
    dist = ", ".join(f"{n} = {v:.3g}" for n, v in zip(trial.names, trial.physical, strict=False))
    plot_robot(trajectory_from_tf(passed), args.out,
               title=f"live/tf of trial {trial.trial_id} ({dist}): {trial.reason or 'recovered'} after "
                     f"{trial.sim_duration:.2f} s, as the live view published it")
    print(args.out)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
