"""Every conversion between this package's ROS messages and the core's objects, in one place.

The nodes are adapters: they turn a message into the core's request fields (the goals'
placeholders ``-1`` and ``""`` mean "not given": None), call the core, and turn what it
returns (results, records, trajectories) into messages. Nothing here validates a setting;
the core does, once, and names the field. What can fail here is only a message that has no
core meaning (names and values of different lengths).

- MinRad: :func:`minrad_goal`, :func:`minrad_request`, :func:`minrad_feedback`,
  :func:`add_trial`, :func:`add_iteration`, :func:`minrad_result`
- Optimize: :func:`optimize_request`, :func:`optimize_feedback`, :func:`optimize_result`, and
  for the candidates' MinRad goals :func:`experiment_reference`, :func:`candidate_goal`,
  :func:`candidate_result`
- simulator and replay: :func:`disturbance_vector`, :func:`wrench_disturbance`,
  :func:`trial_outcome`, :func:`trajectory_frames`, :func:`joint_state`, :func:`base_pose`,
  :func:`transforms` (``/tf``), :func:`robot_description`
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np
from geometry_msgs.msg import PoseStamped, TransformStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from robustness_interfaces.action import MinRad, Optimize
from robustness_interfaces.msg import TrialOutcome

from ..core.minrad.result import MinRadResult
from ..core.minrad.settings import MinRadSettings, RequestError
from ..core.model.experiment import Experiment, ExperimentError, load_experiment
from ..core.model.records import IterationRecord, TrialRecord
from ..core.model.spaces import DisturbanceSpace
from ..core.model.system import TrialResult
from ..core.model.trust import LoadPolicy
from ..core.optimize.evaluate import Candidate, CandidateResult
from ..core.optimize.records import GenerationRecord
from ..core.optimize.result import OptimizationResult

try:  # tf2_msgs comes with every ROS install; the embedded set-up builds a stand-in (vendor/)
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - a set-up without it publishes no /tf
    TFMessage = None
HAS_TF = TFMessage is not None

UNSET_INT = -1       # an integer goal field left at its default
UNSET_FLOAT = -1.0   # a float goal field left at its default
PUSH_KINDS = {"push_x": 0, "push_y": 1, "push_z": 2}  # disturbance kinds a wrench's force maps onto

MINRAD_INTS = ("samples", "iterations", "seed", "refine_budget", "verify_samples")
MINRAD_FLOATS = ("max_radius", "confidence")
MINRAD_STRINGS = ("strategy", "log_mode")
OPTIMIZE_INTS = ("budget", "resolution", "popsize", "samples", "iterations", "seed", "max_generations")
OPTIMIZE_FLOATS = ("sigma0", "max_time")


def _given(goal, ints=(), floats=(), strings=()) -> dict:
    """The goal fields that were set, by name (placeholders left out)."""
    out = {name: getattr(goal, name) for name in ints if getattr(goal, name) != UNSET_INT}
    out.update({name: getattr(goal, name) for name in floats if getattr(goal, name) != UNSET_FLOAT})
    out.update({name: getattr(goal, name) for name in strings if getattr(goal, name)})
    return out


# --- MinRad ---------------------------------------------------------------------------


def minrad_goal(experiment: str, parameters: Mapping[str, float] | None = None, **fields) -> MinRad.Goal:
    """A MinRad goal for ``experiment`` with design ``parameters`` and the given
    :class:`MinRadSettings` ``fields`` (None: the placeholder, the server's default)."""
    names = list(parameters or {})
    goal = MinRad.Goal(experiment=experiment, parameter_names=names,
                       parameter_values=[float(parameters[n]) for n in names])
    for name, value in fields.items():
        if value is not None:
            setattr(goal, name, value)
    return goal


def _design_parameters(goal: MinRad.Goal) -> dict[str, float]:
    names, values = list(goal.parameter_names), list(goal.parameter_values)
    if len(names) != len(values):  # no mapping to hand to the core
        raise RequestError("parameter_values", f"has {len(values)} entries for {len(names)} parameter_names")
    return dict(zip(names, values, strict=True))


def minrad_request(goal: MinRad.Goal) -> dict:
    """The goal as the arguments of :meth:`MinRadRun.from_request`: ``experiment``,
    ``parameters`` and the settings that were given."""
    return {"experiment": goal.experiment,
            "parameters": _design_parameters(goal),
            **_given(goal, MINRAD_INTS, MINRAD_FLOATS, MINRAD_STRINGS)}


def minrad_feedback(settings: MinRadSettings) -> MinRad.Feedback:
    """The feedback of a run before its first trial."""
    return MinRad.Feedback(iterations=settings.iterations, samples_total=settings.samples,
                           radius_upper=settings.max_radius, radius=settings.max_radius)


def add_trial(feedback: MinRad.Feedback, record: TrialRecord) -> None:
    """Count a finished trial into the feedback (the zero-disturbance check before iteration
    0 counts as a simulation only)."""
    feedback.simulations += 1
    if record.iteration < 0:
        return
    if record.iteration != feedback.iteration:
        feedback.samples_done = feedback.failures = 0
    feedback.phase = record.phase
    feedback.samples_done += 1
    feedback.radius = record.radius
    feedback.iteration = record.iteration
    if not record.result.recovered:
        feedback.failures += 1


def add_iteration(feedback: MinRad.Feedback, record: IterationRecord) -> None:
    """Put a finished iteration's bracket and counts into the feedback."""
    feedback.iteration = record.iteration
    feedback.phase = record.phase
    feedback.radius = record.radius
    feedback.radius_lower = record.radius_lower
    feedback.radius_upper = record.radius_upper
    feedback.samples_done = record.samples_done
    feedback.failures = record.failures
    feedback.simulations = record.simulations


def minrad_result(result: MinRadResult) -> MinRad.Result:
    """The result message of a finished (or cancelled) run; ``success`` and ``message`` are
    the goal's ending's to set."""
    fields = result.summary_fields("")  # the same numbers the log's /summary holds
    for name in ("experiment", "seed"):
        del fields[name]
    return MinRad.Result(
        **fields,
        closest_failure_norm=float(result.closest_failure_norm) if result.certified else 0.0,
        history=[float(h.radius) for h in result.history],
        history_recovered=[bool(h.all_recovered) for h in result.history],
        history_phase=[str(h.phase) for h in result.history],
        log_path=absolute(result.log_path),
    )


def absolute(path) -> str:
    """A result's path as an absolute one ("" stays ""): the client does not share the
    server's working directory."""
    return str(Path(path).resolve()) if path else ""


# --- Optimize -------------------------------------------------------------------------


def optimize_request(goal: Optimize.Goal) -> dict:
    """The goal as the arguments of :meth:`Optimization.from_request`: ``experiment``,
    ``resume`` (None when not given) and the settings and limits that were given."""
    fields = _given(goal, OPTIMIZE_INTS, OPTIMIZE_FLOATS, ("method",))
    return {"experiment": goal.experiment, "resume": goal.resume or None, **fields}


def optimize_feedback(record: GenerationRecord, budget: int, names: list[str]) -> Optimize.Feedback:
    """The feedback after a generation: the best design so far, in ``names`` order."""
    return Optimize.Feedback(generation=record.generation, evaluations=record.evaluations, budget=budget,
                             best_radius=float(record.best_radius),
                             best_parameters=[float(record.best_parameters[k]) for k in names],
                             sigma=float(record.sigma))


def optimize_result(result: OptimizationResult) -> Optimize.Result:
    """The result message of a finished (or cancelled) optimisation; ``message`` says why it
    stopped, ``success`` is the goal's ending's to set."""
    names = list(result.parameter_names)
    best, mean = result.best, result.mean
    return Optimize.Result(
        cancelled=bool(result.cancelled), parameter_names=names,
        best_parameters=[float(best.parameters[k]) for k in names] if best else [],
        best_radius_lower=float(best.radius) if best else 0.0,
        best_radius_upper=float(best.radius_upper) if best else 0.0,
        mean_parameters=[float(mean.parameters[k]) for k in names] if mean else [],
        evaluations=result.evaluations, generations=result.generations,
        history_best=[float(h.best_radius) for h in result.history], report_path=absolute(result.report_path),
        warnings=list(result.warnings), message="; ".join(result.stop_reasons))


def experiment_reference(experiment: Experiment, field: str = "resume", policy: LoadPolicy | None = None) -> str:
    """How the candidates' MinRad goals name the run's experiment: by name, or by its file
    (an absolute path: the minrad server may run elsewhere) when that is what gives the same
    document (loaded as ``policy`` allows). Raises a :class:`RequestError` naming ``field``
    when neither does."""
    for reference in (experiment.name, str(Path(experiment.source).resolve()) if experiment.source else ""):
        try:
            if reference and load_experiment(reference, policy=policy).raw == experiment.raw:
                return reference
        except ExperimentError:
            pass
    raise RequestError(field, f"the run's experiment {experiment.name!r} is not one the minrad server can load "
                              "as it was (was it changed, made with --set overrides, or is its file outside "
                              "the node's experiment_directories?)")


def candidate_goal(candidate: Candidate, experiment: str, settings: MinRadSettings, log_mode: str,
                   backend: str = "") -> MinRad.Goal:
    """The MinRad goal measuring one candidate: the run's minRad settings at the
    candidate's seed, logged as ``log_mode`` ("" = the experiment's), on ``backend``."""
    return minrad_goal(experiment, candidate.parameters, samples=settings.samples, iterations=settings.iterations,
                       max_radius=settings.max_radius, strategy=settings.strategy, seed=int(candidate.seed),
                       log_mode=log_mode, refine_budget=settings.refine_budget,
                       verify_samples=settings.verify_samples, confidence=settings.confidence, backend=backend)


OPTIMIZE_BACKENDS = ("", "ros")


def optimize_backend(goal: Optimize.Goal) -> str:
    """The backend of an Optimize goal's MinRad goals; a RequestError naming the field otherwise."""
    if goal.backend not in OPTIMIZE_BACKENDS:
        raise RequestError("backend", f"{goal.backend!r}: '' (the minrad server's own backend) or 'ros' "
                           "(simulator_node processes spawned with each candidate's design)")
    return goal.backend


def candidate_result(result: MinRad.Result, cancelled: bool = False) -> CandidateResult:
    """A candidate's robustness from its MinRad goal's result (``cancelled``: the
    optimisation stopped it)."""
    return CandidateResult(float(result.radius_lower), float(result.radius_upper), float(result.resolution),
                           int(result.simulations), bool(result.cancelled) or cancelled, result.log_path,
                           list(result.warnings), invalid="; ".join(result.attractor_warnings))


# --- simulator and replay -------------------------------------------------------------


def disturbance_vector(space: DisturbanceSpace, names, values) -> np.ndarray:
    """A Disturbance's values as a vector of ``space`` (by name, or in the space's order
    when ``names`` is empty); unknown names or values out of bounds raise the space's error."""
    names, values = list(names), list(values)
    if names:
        if len(names) != len(values):
            raise ValueError(f"{len(names)} names but {len(values)} values")
        return space.vector(dict(zip(names, values, strict=True)))
    return space.vector(values)


def wrench_disturbance(force, space: DisturbanceSpace) -> np.ndarray | None:
    """A wrench's force ``(x, y, z)`` on the space's push dimensions (:data:`PUSH_KINDS`);
    None when the space has none."""
    vector = np.zeros(space.dim)
    mapped = False
    for i, dim in enumerate(space.dimensions):
        if dim.kind in PUSH_KINDS:
            vector[i] = force[PUSH_KINDS[dim.kind]]
            mapped = True
    return vector if mapped else None


def trial_outcome(trial_id: int, space: DisturbanceSpace, disturbance: np.ndarray, result: TrialResult,
                  wall_duration: float) -> TrialOutcome:
    """The outcome message of one trial, its header naming the trial (its stamp is the node's to set)."""
    normalized = [float(v) for v in space.to_normalized(disturbance)]
    outcome = TrialOutcome(trial_id=trial_id, names=list(space.names), normalized=normalized,
                        physical=[float(v) for v in disturbance], recovered=bool(result.recovered),
                        reason=result.reason, sim_duration=float(result.sim_duration), wall_duration=wall_duration,
                        radius=float(np.linalg.norm(normalized)), counted=True)
    outcome.header.frame_id = f"trial_{trial_id}"  # as in the logs: not a pose, so the trial's id
    return outcome


class Frame(NamedTuple):
    """One step of a trajectory to publish: time (s), joint names and states, base pose
    ``(x, y, z, qx, qy, qz, qw)`` or None for a fixed base, and the link frames as TF
    (child frames, parent frames, (L, 7) transforms) or None."""

    t: float
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray | list
    base_pose: np.ndarray | None
    links: tuple[list[str], list[str], np.ndarray] | None = None


def trajectory_frames(trajectory, offset: float = 0.0) -> list[Frame]:
    """The steps of a core trajectory as frames, their times shifted by ``offset``."""
    if trajectory is None or len(trajectory) == 0:
        return []
    names = list(trajectory.names)
    links = getattr(trajectory, "links", None)
    return [Frame(offset + float(trajectory.t[k]), names, trajectory.position[k], trajectory.velocity[k],
                  [] if trajectory.effort is None else trajectory.effort[k],
                  None if trajectory.base_pose is None else trajectory.base_pose[k],
                  None if not links else (links, trajectory.link_parents, trajectory.link_transforms[k]))
            for k in range(len(trajectory))]


def joint_state(frame: Frame, stamp, frame_id: str = "") -> JointState:
    msg = JointState(name=frame.names, position=[float(v) for v in frame.position],
                     velocity=[float(v) for v in frame.velocity], effort=[float(v) for v in frame.effort])
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    return msg


def transforms(frame: Frame, stamp) -> TFMessage | None:
    """The frame's link frames as a ``tf2_msgs/TFMessage``; None without link frames or
    without tf2_msgs (:data:`HAS_TF`)."""
    if frame.links is None or not HAS_TF:
        return None
    children, parents, values = frame.links
    msg = TFMessage()
    for child, parent, value in zip(children, parents, values, strict=True):
        t = TransformStamped(child_frame_id=child)
        t.header.stamp = stamp
        t.header.frame_id = parent
        v, r = t.transform.translation, t.transform.rotation
        v.x, v.y, v.z, r.x, r.y, r.z, r.w = (float(x) for x in value)
        msg.transforms.append(t)
    return msg


def robot_description(text: str) -> String:
    return String(data=text)


def base_pose(frame: Frame, stamp) -> PoseStamped | None:
    """The frame's base pose in ``world``; None for a fixed-base system."""
    if frame.base_pose is None:
        return None
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = "world"
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in frame.base_pose)
    return msg
