"""One minRad run: what it simulates, its settings and where its records go, run once.

A :class:`MinRadRun` is built once at the edge and checked whole there (the experiment and its
system's options, the design, the :class:`MinRadSettings`, the log directory; every error names
its field) before a log exists or a worker starts. :meth:`MinRadRun.execute` then runs it
through the caller's pool with one :class:`~.context.RunContext` (the caller's sinks and stop):

1. an experiment's attractor check: the origin, and probes from a tiny sphere around it whose
   distance to the attractor must not grow (:mod:`.attractor_check`);
2. the log opened (its run info carries what the check found) and handed the check's trials;
   a settled state that is no attractor is refused now, the log keeping the trials that showed it;
3. the strategy (:data:`STRATEGY_TYPES`, chosen by the ``strategy`` setting, each with its own
   settings) over the one engine (:class:`~.session.Session`), which runs points ahead of need
   on the pool's idle workers;
4. the result (:meth:`MinRadResult.of_run`) written to the log's ``/summary``; the log is
   closed whatever happens, so a cancelled or failed run leaves a readable file.

The CLI, the minrad server, the optimiser (a run per candidate) and the Python API
(:func:`estimate_min_radius`, :func:`run_experiment_minrad`) all call it.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Mapping

from ..evaluation import CallableSystemFactory, ExperimentSystemFactory, make_pool
from ..evaluation.contract import EvaluationPool
from ..evaluation.factories import ProbeFactory
from ..logs.run_info import make_run_info
from ..logs.writer import RunLog
from ..model.experiment import Experiment, ExperimentError, load_experiment
from ..model.minrad_settings import STRATEGIES, MinRadSettings
from ..model.options import RequestError
from ..model.spaces import DisturbanceSpace
from ..model.trust import LoadPolicy
from ..systems.registry import check_system, robot_description
from .attractor_check import AttractorCheck, check_experiment, probe_times, refuse_unstable
from .bisection import Adaptive, Bisection
from .context import OnIteration, OnTrial, RunContext, ShouldStop
from .critical import Critical
from .result import MinRadResult
from .session import Session

STRATEGY_TYPES = {cls.name: cls for cls in (Critical, Bisection, Adaptive)}  # the settings table's strategies
assert tuple(STRATEGY_TYPES) == STRATEGIES, "every strategy of the settings table has its class here"

LogOpener = Callable[[list[str]], RunLog]  # the attractor check's warnings -> the run's open log


def request_experiment(experiment: str | Experiment, policy: LoadPolicy | None = None) -> Experiment:
    """The experiment a request names (a name from ``config/`` or a YAML path, loaded as
    ``policy`` allows: ``core/model/trust.py``), or the one given, checked whole: its system's
    own options too (``systems/registry.check_system``). A :class:`RequestError` names
    ``experiment``."""
    if not isinstance(experiment, (str, Experiment)) or not experiment:
        raise RequestError("experiment", "is empty; name one of the experiments in config/")
    try:
        exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment, policy=policy)
        check_system(exp)
    except ExperimentError as exc:
        raise RequestError("experiment", str(exc)) from None
    return exp


class MinRadRun:
    """One validated run (see the module docstring): ``space`` and the ``factory`` building
    its system, the ``settings``; for an ``experiment`` also the design ``parameters`` (physical
    units, every one of P) and the attractor check; ``record`` asks the system for trajectories;
    ``log`` opens the run's log once the check is done (None: no log)."""

    def __init__(self, space: DisturbanceSpace, settings: MinRadSettings, factory, *,
                 experiment: Experiment | None = None, parameters: Mapping[str, float] | None = None,
                 record: bool = False, log: LogOpener | None = None):
        self.space, self.settings, self.factory = space, settings, factory
        self.experiment = experiment
        self.parameters = None if parameters is None else dict(parameters)
        self.record = record
        self.log = log
        self.log_path: str | None = None

    @classmethod
    def of_experiment(cls, experiment: Experiment, settings: MinRadSettings,
                      parameters: Mapping[str, float] | None = None, *, factory=None, record: bool = False,
                      log: LogOpener | None = None) -> MinRadRun:
        """A run of ``experiment``'s system with the design ``parameters`` (defaults for the
        rest; a :class:`RequestError` names ``parameters``)."""
        values = experiment.design(parameters)
        return cls(experiment.space, settings, factory or ExperimentSystemFactory.from_experiment(experiment),
                   experiment=experiment, parameters=values, record=record, log=log)

    @classmethod
    def from_request(cls, experiment: str | Experiment, parameters: Mapping[str, float] | None = None, *,
                     log_directory: str | None = None, command: str = "", policy: LoadPolicy | None = None,
                     **fields) -> MinRadRun:
        """Validate a request: the experiment (a name, a path or an :class:`Experiment`, loaded as
        ``policy`` allows: ``core/model/trust.py``) and its system's options, design ``parameters``
        and the settings ``fields`` (None or "" = the experiment's); logged as ``log_mode`` says
        to ``log_directory`` (default the experiment's ``log.directory``). Raises
        :class:`RequestError` naming the field."""
        exp = request_experiment(experiment, policy)
        values = exp.design(parameters)
        settings = MinRadSettings.for_experiment(exp, **fields)
        factory = ExperimentSystemFactory.from_experiment(exp)
        directory = log_directory or exp.log.directory
        if settings.log_mode != "off":  # an unwritable log directory is an error now, not after the run
            try:
                RunLog.check_writable(directory)
            except Exception as exc:  # LogSetupError: the log directory is the problem
                raise RequestError("log_directory", str(exc)) from None

        def open_log(warnings: list[str]) -> RunLog:
            info = make_run_info(exp, parameters=values, seed=settings.seed, command=command or None,
                                 warnings=warnings)
            description = robot_description(exp, values) if settings.log_mode != "off" else None
            return RunLog.create(directory, info, settings.log_mode, exp.log.decimation, exp.log.max_steps,
                                 dt=exp.system.dt, robot_description=description)

        return cls(exp.space, settings, factory, experiment=exp, parameters=values,
                   record=settings.log_mode in ("failures", "all"), log=open_log)

    def attractor_check(self, pool: EvaluationPool, should_stop: ShouldStop | None = None) -> AttractorCheck:
        """The experiment's attractor check through ``pool`` (:mod:`.attractor_check`): the
        origin on the run's system, the probes on the same system in the workers that hold it."""
        exp = self.experiment
        evaluate = functools.partial(pool.evaluate, self.factory, parameters=self.parameters, record=self.record)
        probe = functools.partial(pool.evaluate, ProbeFactory(self.factory, probe_times(exp.attractor.stability_horizon)),
                                  parameters=self.parameters)
        return check_experiment(exp, evaluate, self.settings.seed, should_stop, probe)

    def execute(self, pool: EvaluationPool, *sinks, on_trial: OnTrial | None = None,
                on_iteration: OnIteration | None = None, on_extra: OnTrial | None = None,
                should_stop: ShouldStop | None = None) -> MinRadResult:
        """Run through ``pool``, reporting to ``sinks`` (objects with ``trial`` and ``iteration``
        methods) and the callbacks, stopping when ``should_stop`` (:mod:`.context`)."""
        context = RunContext(*sinks, on_trial=on_trial, on_iteration=on_iteration, on_extra=on_extra,
                             should_stop=should_stop)
        s, exp = self.settings, self.experiment
        evaluate = functools.partial(pool.evaluate, self.factory, parameters=self.parameters, record=self.record)
        strategy = STRATEGY_TYPES[s.strategy].from_settings(s)
        check = self.attractor_check(pool, context.should_stop) if exp is not None else None
        log = self.log(check.warnings + check.notes + ([check.problem()] if check.problem() else [])) if self.log else None
        with log if log is not None else contextlib.nullcontext():
            if log is not None:
                self.log_path = str(log.path) if log.path else None
                context.log = log
            session = Session(evaluate, self.space, context, max_radius=s.max_radius, confidence=s.confidence,
                              total=strategy.total, idle_workers=getattr(pool, "idle_workers", None),
                              fold=strategy.folds)
            if check is not None:
                for record in check.records:
                    context.trial(record)
                refuse_unstable(exp, check)  # the log keeps the trials that showed it
                session.start_after(check)
            result = MinRadResult.of_run(strategy.run(session), session, s)
            if log is not None:
                log.summary(result.summary_fields(exp.name))
        result.log_path = self.log_path
        return result


def estimate_min_radius(
    recovers: Callable | None = None,
    space: DisturbanceSpace | None = None,
    *,
    batch: Callable | None = None,
    settings: MinRadSettings | None = None,
    workers: int | None = None,
    trial_timeout: float | None = None,
    on_trial: OnTrial | None = None,
    on_iteration: OnIteration | None = None,
    should_stop: ShouldStop | None = None,
    **fields,
) -> MinRadResult:
    """Minimal radius of the set where ``recovers`` (physical units) is true.

    Settings are ``settings`` or the keyword ``fields`` of :class:`MinRadSettings`
    (``samples``, ``iterations``, ``max_radius``, ``strategy``, ``seed``, ``confidence`` ...:
    docs/core.md's settings table). ``workers > 1`` evaluates in that many processes (the
    callables must be picklable, i.e. defined at module level); the result is the same as with
    one worker.
    """
    if not isinstance(space, DisturbanceSpace):
        raise TypeError(f"space must be a DisturbanceSpace, got {space!r}")
    if recovers is None and batch is None:
        raise TypeError("estimate_min_radius needs recovers= (one disturbance -> bool) or batch= ((n, d) -> bools)")
    settings = settings if settings is not None else MinRadSettings(**fields)
    if workers is not None:
        settings = settings.replace(workers=workers)
    run = MinRadRun(space, settings, CallableSystemFactory(space, recovers, batch))
    kwargs = {"trial_timeout": trial_timeout} if settings.workers > 1 else {}
    with make_pool(settings.workers, **kwargs) as pool:
        return run.execute(pool, on_trial=on_trial, on_iteration=on_iteration, should_stop=should_stop)


def run_experiment_minrad(
    experiment: Experiment,
    pool: EvaluationPool,
    *,
    parameters: Mapping[str, float] | None = None,
    settings: MinRadSettings | None = None,
    record: bool = False,
    on_trial: OnTrial | None = None,
    on_iteration: OnIteration | None = None,
    should_stop: ShouldStop | None = None,
    factory=None,
    on_extra: OnTrial | None = None,
    **fields,
) -> MinRadResult:
    """minRad on ``experiment``'s system through ``pool``, without a log.

    ``settings`` (or the ``fields`` of :meth:`MinRadSettings.for_experiment`: what is not
    given takes the experiment's ``minrad`` defaults); ``parameters`` are design parameters
    in physical units (unknown or out-of-bounds names raise a ``RequestError`` naming
    ``parameters``); ``record`` asks systems for trajectories (they reach ``on_trial``);
    ``on_extra`` gets the trials that ran but are not counted (a log keeps them)."""
    settings = settings if settings is not None else MinRadSettings.for_experiment(experiment, **fields)
    run = MinRadRun.of_experiment(experiment, settings, parameters, factory=factory, record=record)
    return run.execute(pool, on_trial=on_trial, on_iteration=on_iteration, on_extra=on_extra,
                       should_stop=should_stop)
