"""A logged minRad run of an experiment: the one call the CLI and the ROS minrad server share.

``MinRadRun.from_request`` validates a request (:func:`requests.resolve_minrad`, errors name
the field) and prepares the run's MCAP log; ``execute(pool, ...)`` runs minRad through the
caller's pool, writes every trial and iteration to the log and always closes it, so a
cancelled or failed run leaves a readable file.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from ..evaluation.contract import EvaluationPool
from ..evaluation.pools import open_pool  # noqa: F401  (it lived here; callers now import it from evaluation)
from ..logs.writer import RunLog, make_run_info
from ..model.experiment import Experiment
from .algorithm import STRATEGIES, IterationRecord, MinRadResult, TrialRecord
from .api import run_experiment_minrad
from .settings import MinRadSettings, RequestError, resolve_minrad


class MinRadRun:
    """A validated minRad request plus its log (opened on ``execute``)."""

    def __init__(self, settings: MinRadSettings, log_directory: str | None = None, command: str = ""):
        self.settings = settings
        self.log_directory = log_directory
        self.command = command
        self.log_path: str | None = None
        if settings.log_mode != "off":  # an unwritable log directory is an error now, not after the run
            RunLog.check_writable(log_directory or settings.experiment.log.directory)

    @classmethod
    def from_request(cls, experiment: str | Experiment, parameters: Mapping[str, float] | None = None, *,
                     log_directory: str | None = None, command: str = "", **fields) -> MinRadRun:
        """Validate ``fields`` (samples, iterations, max_radius, strategy, seed, log_mode;
        ``None`` = experiment default); raises :class:`RequestError` naming the field."""
        settings = resolve_minrad(experiment, parameters, strategies=STRATEGIES, **fields)
        try:
            return cls(settings, log_directory, command)
        except Exception as exc:  # LogSetupError and friends: the log_directory is the problem
            raise RequestError("log_directory", str(exc)) from None

    def execute(self, pool: EvaluationPool, *, on_trial: Callable[[TrialRecord], None] | None = None,
                on_iteration: Callable[[IterationRecord], None] | None = None,
                should_stop: Callable[[], bool] | None = None) -> MinRadResult:
        """Run minRad through ``pool``; the log is closed whatever happens."""
        s = self.settings
        experiment = s.experiment.with_overrides({"log.mode": s.log_mode}) if s.log_mode != s.experiment.log.mode \
            else s.experiment
        info = make_run_info(experiment, parameters=s.parameters, seed=s.seed, command=self.command or None)
        log = RunLog.for_experiment(experiment, info, directory=self.log_directory)
        self.log_path = str(log.path) if log.path else None
        names = experiment.space.names

        def trial(record: TrialRecord) -> None:
            log.trial(record.trial_id, record.iteration, record.radius, names, record.normalized,
                      record.disturbance, record.result)
            if on_trial is not None:
                on_trial(record)

        def iteration(record: IterationRecord) -> None:
            log.iteration(record.iteration, record.radius, record.radius_lower, record.radius_upper,
                          record.samples_done, record.samples_total, record.failures, record.all_recovered)
            if on_iteration is not None:
                on_iteration(record)

        with log:
            result = run_experiment_minrad(
                s.experiment, pool, parameters=s.parameters, samples=s.samples, iterations=s.iterations,
                max_radius=s.max_radius, strategy=s.strategy, seed=s.seed, record=log.record_trajectories,
                on_trial=trial, on_iteration=iteration, should_stop=should_stop)
        result.log_path = self.log_path
        return result

