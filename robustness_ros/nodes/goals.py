"""Sending an action goal, and getting its result, so that a lost answer does not hang.

Right after discovery Fast DDS may drop a service *response* (the server has not yet
matched the client's response reader: "failed to send response ... client will not receive
response"); the request itself arrived. For an action goal the server then runs a goal
whose client never hears it was accepted. ``send_goal`` waits ``attempt`` seconds for the
acceptance; on silence it cancels that goal by its id (the cancel *request* reaches the
server, so the orphan stops) and sends the goal again under a new id. Feedback is passed on
only for the goal in force, so an orphan's feedback never mixes in.

The result answer can be lost the same way. The status topic (reliable, transient local)
still says when a goal ended, so :class:`ResultRetry` asks again for a result that has not
arrived ``grace`` seconds after its goal ended (asking again is harmless: the server keeps
results for its ``result_timeout``).
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle
from unique_identifier_msgs.msg import UUID


def new_goal_id() -> UUID:
    """A fresh random goal id (what rclpy would generate, but known before sending)."""
    return UUID(uuid=list(uuid.uuid4().bytes))


def wait_event(future, timeout: float):
    """Wait for a future that another thread's executor completes; its result, or None."""
    done = threading.Event()
    future.add_done_callback(lambda _f: done.set())
    return future.result() if done.wait(timeout) else None


def cancel_unanswered(action: ActionClient, goal_id: UUID):
    """Ask the server to cancel a goal whose acceptance never reached us (fire and forget)."""
    accepted = action._action_type.Impl.SendGoalService.Response(accepted=True)  # what the lost answer said
    return ClientGoalHandle(action, goal_id, accepted).cancel_goal_async()


def send_goal(action: ActionClient, goal, *, feedback_callback: Callable | None = None,
              wait: Callable = wait_event, attempt: float = 10.0, attempts: int = 3,
              on_retry: Callable[[int], None] | None = None) -> ClientGoalHandle:
    """Send ``goal`` and return its goal handle (accepted or rejected).

    ``wait(future, seconds)`` returns the future's result or None on timeout: ``wait_event``
    when an executor spins elsewhere, or a spinning wait such as ``ClientNode.spin_until``.
    Raises ``TimeoutError`` when none of ``attempts`` tries got an answer."""
    current = [b""]

    def on_feedback(msg):
        if bytes(msg.goal_id.uuid) == current[0]:
            feedback_callback(msg)

    for n in range(1, attempts + 1):
        goal_id = new_goal_id()
        current[0] = bytes(goal_id.uuid)
        future = action.send_goal_async(goal, feedback_callback=on_feedback if feedback_callback else None,
                                        goal_uuid=goal_id)
        handle = wait(future, attempt)
        if handle is not None:
            return handle
        future.add_done_callback(lambda f: f.exception())  # abandoned: a late error is nobody's to report
        cancel_unanswered(action, goal_id).add_done_callback(lambda f: f.exception())
        if on_retry is not None and n < attempts:
            on_retry(n)
    raise TimeoutError(f"the action server did not answer the goal ({attempts} tries, {attempt:g} s each)")


ENDED = (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_CANCELED, GoalStatus.STATUS_ABORTED)


class ResultRetry:
    """Re-requests results that are overdue: :meth:`poll` is called regularly for each goal
    still without a result; once the goal's status has said "ended" for ``grace`` seconds it
    requests the result again, its answer going to ``on_result(future)``."""

    def __init__(self, grace: float = 5.0):
        self.grace = grace
        self._ended_at: dict[bytes, float] = {}
        self.requests = 0  # results asked for again (for tests and logs)

    def poll(self, handle: ClientGoalHandle, on_result: Callable) -> None:
        if handle.status not in ENDED:
            return
        key = bytes(handle.goal_id.uuid)
        now = time.monotonic()
        ended_at = self._ended_at.setdefault(key, now)
        if now - ended_at >= self.grace:
            self._ended_at[key] = now
            self.requests += 1
            handle.get_result_async().add_done_callback(on_result)
