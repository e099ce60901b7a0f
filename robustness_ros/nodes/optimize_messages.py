"""The Optimize action's messages: a goal in as an optimisation's request, its generations out
as feedback, its result out as the result message; and, for the candidates' robustness, the
MinRad goals the optimizer node sends and their results read back.

As for MinRad goals (:mod:`.minrad_messages`), placeholders (``-1``, ``""``) mean "not given"
and the core validates every setting once, naming the field.
"""

from __future__ import annotations

from pathlib import Path

from robustness_interfaces.action import MinRad, Optimize

from ..core.model.experiment import Experiment, ExperimentError, load_experiment
from ..core.model.minrad_settings import MinRadSettings
from ..core.model.options import RequestError
from ..core.model.trust import LoadPolicy
from ..core.model.validation_settings import VALIDATION_SETTINGS
from ..core.optimize.evaluate import Candidate, CandidateResult
from ..core.optimize.records import GenerationRecord
from ..core.optimize.result import OptimizationResult
from .minrad_messages import absolute, settings_goal

UNSET_INT = -1       # an integer goal field left at its default
UNSET_FLOAT = -1.0   # a float goal field left at its default
OPTIMIZE_INTS = ("budget", "resolution", "popsize", "samples", "iterations", "seed", "max_generations",
                 *VALIDATION_SETTINGS)
OPTIMIZE_FLOATS = ("sigma0", "max_time")


def _given(goal, ints=(), floats=(), strings=()) -> dict:
    """The goal fields that were set, by name (placeholders left out)."""
    out = {name: getattr(goal, name) for name in ints if getattr(goal, name) != UNSET_INT}
    out.update({name: getattr(goal, name) for name in floats if getattr(goal, name) != UNSET_FLOAT})
    out.update({name: getattr(goal, name) for name in strings if getattr(goal, name)})
    return out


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
        warnings=list(result.warnings), message="; ".join(result.stop_reasons), **held_out_fields(result))


def held_out_fields(result: OptimizationResult) -> dict:
    """The result message's ``held_out_*`` fields (none when there was no validation)."""
    v = result.validation
    if v is None:
        return {}
    names = list(result.parameter_names)
    designs = v.designs

    def column(get):
        return [float(get(d)) for d in designs]

    improvement = v.improvement
    return dict(
        held_out_labels=[d.label for d in designs],
        held_out_parameters=[float(d.parameters[k]) for d in designs for k in names],
        held_out_in_run=column(lambda d: float("nan") if d.in_run is None else d.in_run),
        held_out_lower_mean=column(lambda d: d.lower.mean), held_out_lower_min=column(lambda d: d.lower.min),
        held_out_lower_max=column(lambda d: d.lower.max), held_out_upper_mean=column(lambda d: d.upper.mean),
        held_out_upper_min=column(lambda d: d.upper.min), held_out_upper_max=column(lambda d: d.upper.max),
        held_out_optimistic=[bool(d.optimistic) for d in designs], held_out_seeds=len(v.seeds),
        held_out_samples=int(v.samples), held_out_recommended=int(v.recommended),
        held_out_improvement=improvement.mean, held_out_improvement_min=improvement.min,
        held_out_improvement_max=improvement.max)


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
    return settings_goal(experiment, candidate.parameters, settings, seed=int(candidate.seed), log_mode=log_mode,
                         backend=backend)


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
