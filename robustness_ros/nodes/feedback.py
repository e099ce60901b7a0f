"""Sending a goal's feedback: at most every ``period`` seconds (or at once when forced), and
never the same message twice in a row (an iteration's feedback after its last trial's often
says exactly what that one said)."""

from __future__ import annotations

import time
from collections.abc import Callable


def content(msg) -> tuple:
    """A message's field values, comparable (arrays as tuples)."""
    return tuple(tuple(v) if hasattr(v, "__len__") and not isinstance(v, str) else v
                 for v in (getattr(msg, name) for name in msg.get_fields_and_field_types()))


class FeedbackSender:
    """Publishes ``message`` (updated in place by the caller) through ``publish``."""

    def __init__(self, publish: Callable, message, period: float):
        self.publish = publish
        self.message = message
        self.period = period
        self.sent = 0
        self._last_time = -float("inf")
        self._last: tuple | None = None

    def __call__(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_time < self.period:
            return
        current = content(self.message)
        if current == self._last:
            return
        self._last_time, self._last = now, current
        self.sent += 1
        self.publish(self.message)
