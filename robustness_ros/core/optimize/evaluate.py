"""Evaluating a generation of design candidates: the contract and the pool implementation.

The optimiser hands a generation to an *evaluator*, ``evaluate(candidates, should_stop) ->
results``: a list of :class:`Candidate` (design in physical units plus the minRad seed) in,
one :class:`CandidateResult` per candidate out, in order. :class:`PoolEvaluator` runs one
thread per candidate, each a :class:`~..minrad.run.MinRadRun` logged to the candidate's own
file, on one shared evaluation pool (the pool dispatches their trials fairly, never more
processes than workers); the ROS optimizer node implements the same call with MinRad goals.
Both also give ``held_out(minrad, log)``: the same evaluator measuring with other minRad
settings (the held-out validation's, :mod:`.validation`) into the log ``log(experiment)`` gives.

Scores: ``R*`` takes values on the grid ``h = max_radius 2^-n_i``, so candidates tie. The
optional tie-breaker of :func:`score` (off by default) adds less than one step,
``h * simulations / (simulations cap + 1)``: under common random numbers candidates with the
same bracket tested the same points, so more simulations means more points recovered before
the first failure at the failing radii. That measures the *size* of the failing set above R*,
not R*: on the ellipsoid it prefers unbalanced designs over the balanced optimum (both axes
fail there) and did not improve the optimum found (docs/optimization.md). Under bisection the
closest failure's norm is always ``radius_upper``, so it carries nothing either. The default
handling of flat fitness is therefore pycma's own, made tolerant (:mod:`.search`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ..evaluation.contract import EvaluationPool
from ..logs.optimization_log import OptimizationLog
from ..logs.run_info import make_run_info
from ..minrad.result import MinRadResult
from ..minrad.run import MinRadRun
from ..model.experiment import Experiment
from ..model.minrad_settings import MinRadSettings
from ..model.records import TrialRecord

ShouldStop = Callable[[], bool]
MAX_THREADS = 64  # candidates of one generation in flight at once (each mostly waits on the pool)


@dataclass
class Candidate:
    """One design to evaluate: ``index`` counts evaluations over the whole run."""

    index: int
    generation: int
    x: list[float]                 # normalised P
    parameters: dict[str, float]   # physical units
    seed: int                      # minRad seed (common to the generation)


@dataclass
class CandidateResult:
    """A candidate's robustness: ``R*`` in ``[radius, radius_upper]``."""

    radius: float
    radius_upper: float
    resolution: float
    simulations: int
    cancelled: bool = False
    log_path: str = ""
    warnings: list[str] = field(default_factory=list)
    error: str = ""  # the design could not be evaluated (e.g. no attractor): scored R* = 0
    invalid: str = ""  # its attractor is not the expected one: measured, but scored R* = 0
    parts: dict[str, list[float]] = field(default_factory=dict)  # several experiments: name -> [radius, upper]

    @classmethod
    def failed(cls, message: str, log_path: str = "") -> CandidateResult:
        """A design whose evaluation raised (its system did not settle, ...): R* = 0."""
        return cls(0.0, 0.0, 0.0, 0, log_path=log_path, warnings=[message], error=message)

    @classmethod
    def from_minrad(cls, result: MinRadResult, log_path: str = "") -> CandidateResult:
        return cls(float(result.radius), float(result.radius_upper), float(result.resolution),
                   int(result.simulations), bool(result.cancelled), log_path, list(result.warnings),
                   invalid="; ".join(result.attractor_warnings))


Evaluate = Callable[[Sequence[Candidate], ShouldStop], list[CandidateResult]]


def score(result: CandidateResult, samples: int, iterations: int, tie_break: bool = False) -> float:
    """What the optimiser maximises: the radius plus (with ``tie_break``) less than one
    resolution step growing with the simulations that recovered (module docstring)."""
    if result.invalid or result.error:  # another attractor's radius says nothing about this design's
        return 0.0
    if not tie_break:
        return float(result.radius)
    cap = 1 + samples * iterations
    return float(result.radius) + result.resolution * min(result.simulations, cap) / (cap + 1)


def map_threads(fn: Callable, items: Sequence, max_threads: int = MAX_THREADS) -> list:
    """``[fn(item) for item in items]`` with one thread per item (at most ``max_threads``);
    exceptions propagate after every thread finished."""
    if len(items) <= 1:
        return [fn(item) for item in items]
    with ThreadPoolExecutor(max_workers=min(len(items), max_threads), thread_name_prefix="candidate") as ex:
        futures = [ex.submit(fn, item) for item in items]
        return [f.result() for f in futures]


class PoolEvaluator:
    """Evaluates candidates with minRad through one shared pool, concurrently, each with
    ``minrad`` at the candidate's seed, logging each candidate to its own MCAP file via
    ``log`` (an :class:`OptimizationLog`, may be ``None``)."""

    def __init__(self, experiment: Experiment, pool: EvaluationPool, minrad: MinRadSettings, *,
                 log: OptimizationLog | None = None, on_trial: Callable[[TrialRecord], None] | None = None):
        self.experiment = experiment
        self.pool = pool
        self.minrad = minrad
        self.log = log
        self.on_trial = on_trial
        self._trial_lock = threading.Lock()

    def __call__(self, candidates: Sequence[Candidate], should_stop: ShouldStop) -> list[CandidateResult]:
        return map_threads(lambda c: self.evaluate_one(c, should_stop), list(candidates))

    def held_out(self, minrad: MinRadSettings, log: Callable[[Experiment], OptimizationLog | None]) -> PoolEvaluator:
        """This evaluator with other minRad settings (each candidate's seed still replaces
        theirs), logging to ``log(experiment)``."""
        return PoolEvaluator(self.experiment, self.pool, minrad, log=log(self.experiment), on_trial=self.on_trial)

    def evaluate_one(self, c: Candidate, should_stop: ShouldStop) -> CandidateResult:
        run_log = self.log.candidate(c.index, c.parameters, c.generation) if self.log is not None else None

        def on_trial(rec: TrialRecord) -> None:
            with self._trial_lock:
                self.on_trial(rec)

        try:
            run = MinRadRun.of_experiment(self.experiment, self.minrad.replace(seed=c.seed), c.parameters,
                                          record=run_log is not None and run_log.record_trajectories,
                                          log=None if run_log is None else lambda _warnings: run_log)
            result = run.execute(self.pool, on_trial=on_trial if self.on_trial is not None else None,
                                 should_stop=should_stop)
        except Exception as exc:  # a design the system cannot run is a bad design, not a crashed optimisation
            message = f"candidate {c.index}: {type(exc).__name__}: {exc}"[:500]
            if self.log is not None:
                self.log.record(c.index, 0.0, error=message)
            return CandidateResult.failed(message, str(run_log.path) if run_log is not None and run_log.path else "")
        finally:
            if run_log is not None:
                run_log.close()
        path = str(run_log.path) if run_log is not None and run_log.path else ""
        if self.log is not None:
            self.log.record(c.index, result.radius, radius_upper=float(result.radius_upper), seed=int(c.seed),
                            simulations=int(result.simulations), cancelled=bool(result.cancelled))
        return CandidateResult.from_minrad(result, path)


class MinimumEvaluator:
    """Several experiments on one P at once: every candidate measured by each experiment's
    evaluator (its own D, its own log; the same seed), its R* the minimum over them:
    ``min R_i`` lies in ``[min radius_i, min radius_upper_i]``. A design that cannot be
    evaluated, or settles on another attractor, in any experiment scores 0 (:func:`score`)."""

    def __init__(self, evaluators: dict[str, Evaluate]):
        self.evaluators = dict(evaluators)

    def __call__(self, candidates: Sequence[Candidate], should_stop: ShouldStop) -> list[CandidateResult]:
        names = list(self.evaluators)
        per = map_threads(lambda name: self.evaluators[name](candidates, should_stop), names)
        return [self.combine(dict(zip(names, results, strict=True))) for results in zip(*per, strict=True)]

    @staticmethod
    def combine(results: dict[str, CandidateResult]) -> CandidateResult:
        """One candidate's results per experiment as one (the minimum; the parts by name)."""
        rs = list(results.values())

        def tagged(attr: str) -> str:
            return "; ".join(f"{n}: {getattr(r, attr)}" for n, r in results.items() if getattr(r, attr))

        return CandidateResult(
            min(r.radius for r in rs), min(r.radius_upper for r in rs), max(r.resolution for r in rs),
            sum(r.simulations for r in rs), any(r.cancelled for r in rs), "; ".join(r.log_path for r in rs if r.log_path),
            [f"{n}: {w}" for n, r in results.items() for w in r.warnings], tagged("error"), tagged("invalid"),
            {n: [float(r.radius), float(r.radius_upper)] for n, r in results.items()})

    def held_out(self, minrad: MinRadSettings, log) -> MinimumEvaluator:
        return MinimumEvaluator({n: e.held_out(minrad, log) for n, e in self.evaluators.items()})


def optimization_log(experiment: Experiment, directory, seed: int, mode: str, command: str = "",
                     kind: str = "candidate") -> OptimizationLog:
    """The per-candidate MCAP logs of an optimisation of ``experiment`` in ``directory``
    (``kind`` names the files: ``candidate-0000.mcap``, ``held-out-0000.mcap``)."""
    info = make_run_info(experiment, seed=seed, command=command or None)
    cfg = experiment.log
    return OptimizationLog(directory, info, mode=mode, decimation=cfg.decimation, max_steps=cfg.max_steps,
                           dt=experiment.system.dt, kind=kind)


def parameters_of(experiment: Experiment, x) -> dict[str, float]:
    """Physical design parameters (clipped into their bounds) of a normalised point."""
    space = experiment.parameters
    values = np.clip(space.to_physical(np.clip(np.asarray(x, dtype=float), 0.0, 1.0)),
                     [p.lower for p in space.parameters], [p.upper for p in space.parameters])
    return space.as_dict(values)

