"""Simulated time for the nodes that know it: ``/clock`` (rosgraph_msgs/Clock) and wall-clock timers.

With ``use_sim_time:=true`` (rclpy's parameter, on every node) a node's clock follows
``/clock``; its timers then fire only as ``/clock`` advances. A node that *is* the clock
(simulator_node: the time it simulates; replay_node: the log's time) publishes ``/clock``
itself (:class:`SimClock`) and drives its publishing from a :func:`steady_timer`, which fires
in wall-clock time whatever ``use_sim_time`` says, so setting it never stops a publisher.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg

CLOCK_TOPIC = "/clock"  # absolute: one clock per ROS domain, whatever the node's namespace


def time_msg(seconds: float) -> Time:
    """``seconds`` (>= 0) as a builtin_interfaces/Time."""
    sec = int(seconds)
    return Time(sec=sec, nanosec=min(999_999_999, int(round((seconds - sec) * 1e9))))


def steady_timer(node, period: float, callback, callback_group=None):
    """A timer of ``node`` in wall-clock (steady) time: unaffected by ``use_sim_time``."""
    return node.create_timer(period, callback, callback_group=callback_group,
                             clock=Clock(clock_type=ClockType.STEADY_TIME))


class SimClock:
    """A node's simulated time, published on ``/clock`` while the node uses simulated time."""

    def __init__(self, node):
        self.node = node
        self.seconds = 0.0
        self._publisher = node.create_publisher(ClockMsg, CLOCK_TOPIC, 10)

    def active(self) -> bool:
        """True while the node's ``use_sim_time`` is set (it may change at run time)."""
        return bool(self.node.get_parameter("use_sim_time").value)

    def set(self, seconds: float) -> None:
        """Move the clock to ``seconds`` (never backwards) and publish it if active."""
        self.seconds = max(self.seconds, float(seconds))
        if self.active():
            self._publisher.publish(ClockMsg(clock=time_msg(self.seconds)))

    def stamp(self, at: float | None = None) -> Time:
        """The stamp of a message: the simulated time (``at``, else the clock's) when active,
        else the node's clock now."""
        if self.active():
            return time_msg(self.seconds if at is None else at)
        return self.node.get_clock().now().to_msg()
