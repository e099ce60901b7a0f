"""Sending action goals and getting their results so that a lost answer does not hang.

Right after discovery Fast DDS may drop a service *response* (the server has not yet
matched the client's response reader: "failed to send response ... client will not receive
response"); the request itself arrived. For an action goal the server then runs a goal
whose client never hears it was accepted. A goal's acceptance can also be slow for a good
reason: a busy server takes new goals only when an executor thread is free.

:class:`GoalClient` is an ``ActionClient`` that also follows the server's status topic
(reliable, transient local), which says which goals the server accepted and which ended.
``send`` waits for the acceptance answer; when none came within ``attempt`` seconds but the
status lists the goal, the goal runs and only the answer was lost, so the goal is adopted
(its feedback and result still reach this client by goal id). A goal the status does not
list is still queued at the server and is waited for; nothing is sent twice.
:class:`ResultRetry` asks again for a result whose goal the status says ended ``grace``
seconds ago without an answer (the server keeps results for its ``result_timeout``).
A *rejection* whose answer is lost is not detected (rejected goals have no status); this
project's servers accept every goal and reject invalid ones in execute (ABORTED).

A server that leaves the graph is noticed by :class:`ServerWatch`: at once when the client
follows the server's liveliness topic (``<action>/_alive``, goal_server.py) and it lapses,
which it does within seconds of the process ending however it ended; otherwise (another
server) once the graph has listed no server for a while (a SIGKILLed DDS participant stays
in the graph for its lease, ~20 s with Fast DDS's defaults).
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable

from action_msgs.msg import GoalStatus, GoalStatusArray
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import qos_profile_action_status_default
from std_msgs.msg import Empty
from unique_identifier_msgs.msg import UUID

from .goal_server import ALIVE_QOS, alive_topic

ENDED = (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_CANCELED, GoalStatus.STATUS_ABORTED)
LAPSE_GRACE = 2.0  # s a lapsed server liveliness must stay lapsed before the server counts as gone


def new_goal_id() -> UUID:
    """A fresh random goal id (what rclpy would generate, but known before sending)."""
    return UUID(uuid=list(uuid.uuid4().bytes))


def wait_event(future, timeout: float):
    """Wait for a future that another thread's executor completes; its result, or None."""
    done = threading.Event()
    future.add_done_callback(lambda _f: done.set())
    return future.result() if done.wait(timeout) else None


def _retrieve(future) -> None:
    future.exception()  # an abandoned future's late error is nobody's to report


def _cancel_if_accepted(future) -> None:
    """For a goal given up on before its answer came: cancel it if it was accepted after all."""
    if future.exception() is None and future.result().accepted:
        future.result().cancel_goal_async().add_done_callback(_retrieve)


class GoalClient(ActionClient):
    """An ``ActionClient`` that knows its server's goal statuses; see the module docstring."""

    def __init__(self, node, action_type, action_name: str, **kwargs):
        super().__init__(node, action_type, action_name, **kwargs)
        self._statuses: dict[bytes, int] = {}
        self._statuses_lock = threading.Lock()
        self._status_node = node
        self._status_sub = node.create_subscription(
            GoalStatusArray, f"{action_name}/_action/status", self._on_status, qos_profile_action_status_default,
            callback_group=kwargs.get("callback_group"))
        self._alive_count: int | None = None  # servers alive by their liveliness topic (None: never heard)
        self._lapsed_at: float | None = None  # when the count fell to 0
        self._alive_sub = node.create_subscription(
            Empty, alive_topic(action_name), lambda _msg: None, ALIVE_QOS, callback_group=kwargs.get("callback_group"),
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))

    def _on_liveliness(self, info) -> None:
        self._alive_count = info.alive_count
        self._lapsed_at = (self._lapsed_at or time.monotonic()) if info.alive_count == 0 else None

    def server_lapsed(self, grace: float = LAPSE_GRACE) -> bool:
        """True when the server's liveliness topic was alive and has had no live server for
        ``grace`` s (a liveliness assertion late on a starved machine comes back within it)."""
        return self._lapsed_at is not None and time.monotonic() - self._lapsed_at >= grace

    def _on_status(self, msg: GoalStatusArray) -> None:
        statuses = {bytes(s.goal_info.goal_id.uuid): s.status for s in msg.status_list}
        with self._statuses_lock:  # the server lists every goal it keeps: the latest list is the truth
            self._statuses = statuses

    def goal_status(self, goal_id: UUID) -> int | None:
        """The server's last published status of the goal, None if it never listed it."""
        with self._statuses_lock:
            return self._statuses.get(bytes(goal_id.uuid))

    def send(self, goal, *, feedback_callback: Callable | None = None, wait: Callable = wait_event,
             attempt: float = 10.0, timeout: float | None = None, should_stop: Callable[[], bool] | None = None,
             step: float = 1.0) -> ClientGoalHandle | None:
        """Send ``goal``; return its goal handle (accepted or rejected), or None when
        ``should_stop()`` turned true first (the goal is then cancelled if it is accepted later).

        ``wait(future, seconds)`` returns the future's result or None on timeout: ``wait_event``
        when an executor spins elsewhere, or a spinning wait such as ``ClientNode.spin_until``.
        Raises ``TimeoutError`` after ``timeout`` seconds without acceptance (None: no limit)."""
        goal_id = new_goal_id()
        future = self.send_goal_async(goal, feedback_callback=feedback_callback, goal_uuid=goal_id)
        accepted = self._action_type.Impl.SendGoalService.Response(accepted=True)
        start = time.monotonic()
        try:
            while True:
                handle = wait(future, step)
                if handle is not None:
                    return handle
                waited = time.monotonic() - start
                if waited >= attempt and self.goal_status(goal_id) is not None:  # it runs; the answer was lost
                    future.add_done_callback(_retrieve)
                    return ClientGoalHandle(self, goal_id, accepted)
                if should_stop is not None and should_stop():
                    break
                if timeout is not None and waited >= timeout:
                    raise TimeoutError(f"the action server did not accept the goal within {timeout:g} s")
        except BaseException:
            self._give_up(future, goal_id, accepted)
            raise
        self._give_up(future, goal_id, accepted)
        return None

    def _give_up(self, future, goal_id: UUID, accepted) -> None:
        """Leave no goal running that nobody waits for: cancel it by id now (it may run with
        its answer lost) and again if the server accepts it later (it may still be queued)."""
        ClientGoalHandle(self, goal_id, accepted).cancel_goal_async().add_done_callback(_retrieve)
        future.add_done_callback(_cancel_if_accepted)

    def destroy(self):
        self._status_node.destroy_subscription(self._status_sub)
        self._status_node.destroy_subscription(self._alive_sub)
        super().destroy()


class ServerWatch:
    """Says when the client's action server is gone: its liveliness lapsed (a
    :class:`GoalClient` of this project's servers), or it has been unavailable in the graph
    for ``timeout`` seconds; checked at each :meth:`gone` call."""

    def __init__(self, client: ActionClient, timeout: float):
        self.client = client
        self.timeout = timeout
        self._missing_since: float | None = None

    def gone(self) -> bool:
        if getattr(self.client, "server_lapsed", lambda: False)():
            return True
        if self.client.server_is_ready():
            self._missing_since = None
            return False
        now = time.monotonic()
        self._missing_since = self._missing_since or now
        return now - self._missing_since >= self.timeout


class ResultRetry:
    """Re-requests results that are overdue: :meth:`poll` is called regularly for each goal
    still without a result; once ``client``'s status has said the goal ended ``grace``
    seconds ago it requests the result again, its answer going to ``on_result(future)``."""

    def __init__(self, client: GoalClient, grace: float = 5.0):
        self.client = client
        self.grace = grace
        self._ended_at: dict[bytes, float] = {}
        self.requests = 0  # results asked for again (for tests and logs)

    def poll(self, handle: ClientGoalHandle, on_result: Callable) -> None:
        if self.client.goal_status(handle.goal_id) not in ENDED:
            return
        key = bytes(handle.goal_id.uuid)
        now = time.monotonic()
        ended_at = self._ended_at.setdefault(key, now)
        if now - ended_at >= self.grace:
            self._ended_at[key] = now
            self.requests += 1
            handle.get_result_async().add_done_callback(on_result)


def expired(response) -> bool:
    """A result answer for a goal the server no longer knows (its ``result_timeout`` passed)."""
    return response.status == GoalStatus.STATUS_UNKNOWN
