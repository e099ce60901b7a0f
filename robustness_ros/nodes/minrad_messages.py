"""The MinRad action's messages: a goal in as a run's request, its records out as feedback,
its result out as the result message. Used by the minrad server and by whoever sends MinRad
goals (the CLI's ``send minrad``, the optimizer node's candidates).

The goal's setting fields are the settings table's (``core/model/minrad_settings.py``); their
placeholders ``-1`` and ``""`` mean "not given". Nothing here validates a setting: the core
does, once, and names the field. What can fail here is only a goal that has no core meaning
(names and values of different lengths).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from robustness_interfaces.action import MinRad

from ..core.minrad.result import MinRadResult
from ..core.model.minrad_settings import SETTINGS, MinRadSettings
from ..core.model.options import RequestError
from ..core.model.records import IterationRecord, TrialRecord

PLACEHOLDERS = {int: -1, float: -1.0, str: ""}  # a goal field left at its default, by kind
GOAL_SETTINGS = [row for row in SETTINGS.values() if row.goal]
FEEDBACK_PERIOD = 0.2  # s, at most this often per goal between iterations


@dataclass
class MinRadRequest:
    """A goal as the core reads it: the experiment, the design, the settings given (by name;
    :meth:`~..core.minrad.run.MinRadRun.from_request` takes them), and where the trials should
    run (``backend``, ``simulators``)."""

    experiment: str
    parameters: dict[str, float]
    settings: dict = field(default_factory=dict)
    backend: str = ""
    simulators: list[str] = field(default_factory=list)

    @classmethod
    def of(cls, goal: MinRad.Goal, log_mode: str = "") -> MinRadRequest:
        """The request of ``goal`` (``log_mode``: the server's for goals that give none, "" = the
        experiment's)."""
        names, values = list(goal.parameter_names), list(goal.parameter_values)
        if len(names) != len(values):  # no mapping to hand to the core
            raise RequestError("parameter_values", f"has {len(values)} entries for {len(names)} parameter_names")
        given = {row.name: getattr(goal, row.name) for row in GOAL_SETTINGS
                 if getattr(goal, row.name) != PLACEHOLDERS[row.kind]}
        given.setdefault("log_mode", log_mode or None)
        return cls(goal.experiment, dict(zip(names, values, strict=True)), given, goal.backend,
                   list(goal.simulators))


def minrad_goal(experiment: str, parameters: Mapping[str, float] | None = None, **fields) -> MinRad.Goal:
    """A MinRad goal for ``experiment`` with design ``parameters`` and the given settings and
    ``backend`` (None: the placeholder, the server's default)."""
    names = list(parameters or {})
    goal = MinRad.Goal(experiment=experiment, parameter_names=names,
                       parameter_values=[float(parameters[n]) for n in names])
    for name, value in fields.items():
        if value is not None:
            setattr(goal, name, value)
    return goal


def settings_goal(experiment: str, parameters: Mapping[str, float], settings: MinRadSettings, **fields) -> MinRad.Goal:
    """The goal that runs ``settings`` (each goal setting it was given; one that follows others,
    e.g. ``refine_budget``, follows them on the server too; ``fields`` override)."""
    values = {row.name: getattr(settings, row.name) for row in GOAL_SETTINGS if row.name not in settings.derived}
    return minrad_goal(experiment, parameters, **{**values, **fields})


def content(msg) -> tuple:
    """A message's field values, comparable (arrays as tuples)."""
    return tuple(tuple(v) if hasattr(v, "__len__") and not isinstance(v, str) else v
                 for v in (getattr(msg, name) for name in msg.get_fields_and_field_types()))


class MinRadFeedback:
    """A run's records as one goal's feedback (a sink of its run context): every iteration
    at once, trials at most every :data:`FEEDBACK_PERIOD` between them, and never the same
    message twice in a row (an iteration's feedback after its last trial's often says exactly
    what that one said); the zero-disturbance check before iteration 0 counts as a simulation
    only."""

    def __init__(self, settings: MinRadSettings, publish: Callable[[MinRad.Feedback], None]):
        self.msg = MinRad.Feedback(iterations=settings.iterations, samples_total=settings.samples,
                                   radius_upper=settings.max_radius, radius=settings.max_radius)
        self.publish = publish
        self.sent = 0  # messages published
        self._sent_at = -float("inf")
        self._last: tuple | None = None

    def _send(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._sent_at < FEEDBACK_PERIOD:
            return
        current = content(self.msg)
        if current == self._last:
            return
        self._sent_at, self._last = now, current
        self.sent += 1
        self.publish(self.msg)

    def trial(self, record: TrialRecord) -> None:
        fb = self.msg
        fb.simulations += 1
        if record.iteration < 0:
            return
        if record.iteration != fb.iteration:
            fb.samples_done = fb.failures = 0
        fb.phase = record.phase
        fb.samples_done += 1
        fb.radius = record.radius
        fb.iteration = record.iteration
        if not record.result.recovered:
            fb.failures += 1
        self._send()

    def iteration(self, record: IterationRecord) -> None:
        fb = self.msg
        fb.iteration, fb.phase, fb.radius = record.iteration, record.phase, record.radius
        fb.radius_lower, fb.radius_upper = record.radius_lower, record.radius_upper
        fb.samples_done, fb.failures, fb.simulations = record.samples_done, record.failures, record.simulations
        self._send(force=True)


def minrad_result(result: MinRadResult) -> MinRad.Result:
    """The result message of a finished (or cancelled) run; ``success`` and ``message`` are
    the goal's ending's to set."""
    log_path = absolute(result.log_path)
    fields = result.summary_fields("")  # the same numbers the log's /summary holds
    for name in ("experiment", "seed"):
        del fields[name]
    return MinRad.Result(
        **fields,
        closest_failure_norm=float(result.closest_failure_norm) if result.certified else 0.0,
        history=[float(h.radius) for h in result.history],
        history_recovered=[bool(h.all_recovered) for h in result.history],
        history_phase=[str(h.phase) for h in result.history],
        log_path=log_path,
    )


def absolute(path) -> str:
    """A result's path as an absolute one ("" stays ""): the client does not share the
    server's working directory."""
    return str(Path(path).resolve()) if path else ""
