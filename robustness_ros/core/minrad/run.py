"""A logged minRad run of an experiment: the one call the CLI and the ROS minrad server share.

``MinRadRun.from_request`` validates a request (the experiment, the design and the
:class:`~.settings.MinRadSettings`; errors name the field) before any log exists;
``execute(pool, ...)`` runs minRad through the caller's pool, writes every trial (the
ones that ran past a deciding failure too, marked not counted) and iteration to the log
and always closes it, so a cancelled or failed run leaves a readable
file.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping

from ..evaluation import ExperimentSystemFactory
from ..evaluation.contract import EvaluationPool
from ..logs.run_info import make_run_info
from ..logs.writer import RunLog
from ..model.experiment import Experiment
from ..model.records import IterationRecord, TrialRecord
from ..model.registry import robot_description
from ..model.trust import LoadPolicy
from .algorithm import minimal_radius
from .api import attractor_check, refuse_unstable
from .result import MinRadResult
from .settings import MinRadSettings, RequestError, design_parameters, request_experiment


class MinRadRun:
    """A validated minRad request: the experiment, the design, the settings and where the
    log goes. Everything is checked when it is made (:meth:`from_request`), before a log
    exists; :meth:`execute` opens the log, runs and closes it."""

    def __init__(self, experiment: Experiment, parameters: Mapping[str, float], settings: MinRadSettings,
                 log_directory: str | None = None, command: str = ""):
        self.experiment = experiment
        self.parameters = dict(parameters)
        self.settings = settings
        self.log_directory = log_directory or experiment.log.directory
        self.command = command
        self.log_path: str | None = None
        if settings.log_mode != "off":  # an unwritable log directory is an error now, not after the run
            try:
                RunLog.check_writable(self.log_directory)
            except Exception as exc:  # LogSetupError: the log directory is the problem
                raise RequestError("log_directory", str(exc)) from None

    @classmethod
    def from_request(cls, experiment: str | Experiment, parameters: Mapping[str, float] | None = None, *,
                     log_directory: str | None = None, command: str = "", policy: LoadPolicy | None = None,
                     **fields) -> MinRadRun:
        """Validate a request: the experiment (a name, a path or an :class:`Experiment`,
        loaded as ``policy`` allows), design ``parameters`` and the :class:`MinRadSettings`
        ``fields`` (None or "" = the experiment's default). Raises :class:`RequestError`
        naming the field."""
        exp = request_experiment(experiment, policy)
        return cls(exp, design_parameters(exp, parameters), MinRadSettings.for_experiment(exp, **fields),
                   log_directory, command)

    def execute(self, pool: EvaluationPool, *, on_trial: Callable[[TrialRecord], None] | None = None,
                on_iteration: Callable[[IterationRecord], None] | None = None,
                should_stop: Callable[[], bool] | None = None) -> MinRadResult:
        """Run minRad through ``pool``; the log is closed whatever happens."""
        exp, s = self.experiment, self.settings
        factory = ExperimentSystemFactory.from_experiment(exp)
        record = s.log_mode in ("failures", "all")
        evaluate = functools.partial(pool.evaluate, factory, parameters=self.parameters, record=record)
        check = attractor_check(exp, evaluate, s, should_stop=should_stop)  # before the log: its warnings go in
        info = make_run_info(exp, parameters=self.parameters, seed=s.seed, command=self.command or None,
                             warnings=check.warnings + ([check.problem()] if check.problem() else []))
        description = robot_description(exp, self.parameters) if s.log_mode != "off" else None
        log = RunLog.create(self.log_directory, info, s.log_mode, exp.log.decimation, exp.log.max_steps,
                            dt=exp.system.dt, robot_description=description)
        self.log_path = str(log.path) if log.path else None

        def trial(record: TrialRecord) -> None:
            log.trial(record)
            if on_trial is not None:
                on_trial(record)

        def iteration(record: IterationRecord) -> None:
            log.iteration(record)
            if on_iteration is not None:
                on_iteration(record)

        with log:
            for rec in check.records:
                trial(rec)
            refuse_unstable(exp, check)  # the log keeps the trials that showed it
            result = minimal_radius(evaluate, exp.space, s, on_trial=trial, on_iteration=iteration,
                                    should_stop=should_stop, check=check,
                                    on_extra=log.trial if log.enabled else None)
            log.summary(result.summary_fields(exp.name))
        result.log_path = self.log_path
        return result

