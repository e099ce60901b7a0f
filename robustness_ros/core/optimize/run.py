"""Design optimisation: maximise the robustness R*(p) over an experiment's parameter space P.

The search works in normalised P = [0, 1]^m (:mod:`.search`: grid or pycma's CMA-ES); each
generation's candidates are handed together to an *evaluator* (:mod:`.evaluate`):
:class:`~.evaluate.PoolEvaluator` runs minRad through the caller's pool, the ROS optimizer
node sends MinRad goals. Every candidate of generation ``g`` gets the same minRad seed
:func:`generation_seed` (common random numbers: within a generation the designs are
compared on the same sphere points).

    opt = Optimization.create(resolve_optimize("ellipsoid", method="cmaes", budget=40))
    result = opt.run(opt.pool_evaluator(pool))      # or optimize_experiment("ellipsoid", pool)

Budget and limits: at most ``budget`` evaluations (CMA-ES runs whole generations while one
more fits; a grid must fit in the budget), ``max_generations``, ``max_time`` seconds of
wall time (checked between generations), ``should_stop`` (cancel: the generation in
progress is discarded). A design whose evaluation raises (its system finds no attractor)
scores R* = 0 with a warning; if no candidate at all could be evaluated the run raises.
After every generation the run directory gets a checkpoint (:mod:`.checkpoint`);
:meth:`Optimization.resume` continues an interrupted run and gives the same result as an
uninterrupted one with the same seed. Unless cancelled, the run ends with the held-out
validation (:mod:`.validation`): the best designs and the default measured again with fresh
seeds and more samples. The result (:mod:`.result`) names the best evaluated candidate,
(CMA-ES) the distribution mean and the validation; :func:`~.result.write_report` saves
``result.json`` and the plots.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from ..evaluation.contract import EvaluationPool
from ..logs.files import log_file_path
from ..model.experiment import Experiment
from ..model.options import ExperimentError, RequestError
from ..model.trust import FULL_TRUST, LoadPolicy
from . import checkpoint as checkpoint
from .evaluate import Candidate, Evaluate, MinimumEvaluator, PoolEvaluator, optimization_log, parameters_of, score
from .records import CandidateRecord, GenerationRecord, OptimizationState
from .result import OptimizationResult, SearchMean, grid_landscape, write_report
from .search import CmaesSearch, GridSearch, new_search
from .settings import RESUME_CHANGES, OptimizeSettings, resolve_optimize
from .validation import measure, validation_of

DEFAULT_RUNS_DIR = "out/optimize"  # parent of run directories when none is given


def generation_seed(seed: int, generation: int) -> int:
    """The minRad seed of every candidate of ``generation`` (derived, so CRN within a
    generation and fresh sphere points across generations)."""
    return int(np.random.SeedSequence([int(seed), int(generation)]).generate_state(1)[0] & 0x7FFFFFFF)


class Optimization:
    """A validated optimisation bound to its run directory (checkpoints, report, logs):
    the settings, the progress so far (:class:`OptimizationState`) and the search."""

    def __init__(self, settings: OptimizeSettings, run_dir: str | Path, state: OptimizationState | None = None,
                 search=None, command: str = ""):
        self.settings = settings
        self.run_dir = Path(run_dir)
        self.command = command
        self.state = state if state is not None else OptimizationState()
        self.search = search if search is not None else new_search(settings)

    @classmethod
    def create(cls, settings: OptimizeSettings, out: str | Path | None = None, *, parent: str | Path | None = None,
               command: str = "") -> Optimization:
        """A fresh run in ``out`` (created; must not hold a run yet) or in a new uniquely
        named directory under ``parent`` (default ``out/optimize``)."""
        try:
            if out is not None:
                out = Path(out)
                if checkpoint.has_checkpoint(out):
                    raise RequestError("out", f"{out} already holds an optimisation run; resume it instead")
                out.mkdir(parents=True, exist_ok=True)
            else:
                out = log_file_path(parent or DEFAULT_RUNS_DIR, settings.experiment.name, settings.seed, suffix="")
        except OSError as exc:
            raise RequestError("out", f"cannot create the run directory: {exc}") from None
        return cls(settings, out, command=command)

    @classmethod
    def from_request(cls, experiment: str | Experiment | None, *, resume: str | Path | None = None,
                     out: str | Path | None = None, parent: str | Path | None = None, command: str = "",
                     policy: LoadPolicy = FULL_TRUST, admit: Callable[[OptimizeSettings], None] | None = None,
                     **fields) -> Optimization:
        """A new run of a request (``fields`` as for :func:`resolve_optimize`), or with
        ``resume`` the saved run continued; then only the limits and the validation settings
        (:data:`RESUME_CHANGES`) may be given, and an ``experiment`` named too must be the run's. ``policy`` says what the
        request may load (:mod:`..model.trust`; a goal's resumes a run id under ``parent``);
        ``admit`` may refuse the settings (raising) before a run directory is made."""
        if resume is None:
            settings = resolve_optimize(experiment, policy=policy, **fields)
            if admit is not None:
                admit(settings)
            return cls.create(settings, out, parent=parent, command=command)
        extra = sorted(set(fields) - set(RESUME_CHANGES))
        if extra:
            raise RequestError(extra[0], f"cannot be changed when resuming a run (only {', '.join(RESUME_CHANGES)} can)")
        try:
            run_dir = policy.run_directory(resume, parent or DEFAULT_RUNS_DIR)
        except ExperimentError as exc:  # the policy's refusal
            raise RequestError("resume", str(exc)) from None
        opt = cls.resume(run_dir, command=command, policy=policy, **fields)
        if admit is not None:
            admit(opt.settings)
        if experiment and experiment not in (opt.settings.experiment.name, opt.settings.experiment.source):
            raise RequestError("experiment", f"{experiment!r} is not the resumed run's experiment "
                                             f"{opt.settings.experiment.name!r}")
        return opt

    @classmethod
    def resume(cls, run_dir: str | Path, *, budget: int | None = None, max_generations: int | None = None,
               max_time: float | None = None, command: str = "", policy: LoadPolicy = FULL_TRUST,
               **validation) -> Optimization:
        """Continue the run saved in ``run_dir`` (its checkpoint read as ``policy`` allows);
        the limits may be raised (e.g. a larger budget), the ``validate_*`` settings changed."""
        try:
            saved, state, search = checkpoint.load(run_dir, policy)
        except checkpoint.CheckpointError as exc:
            raise RequestError("resume", str(exc)) from None
        settings = saved.with_limits(budget=budget, max_generations=max_generations, max_time=max_time, **validation)
        if isinstance(search, CmaesSearch):
            search.es.opts["maxfevals"] = settings.budget
        return cls(settings, run_dir, state, search, command)

    def _limits(self, elapsed: float) -> list[str]:
        s, st = self.settings, self.state
        reasons = []
        size = self.search.next_size
        if size and st.evaluations + size > s.budget:
            reasons.append(f"budget ({st.evaluations} of {s.budget} evaluations used)")
        if s.max_generations is not None and st.generations >= s.max_generations:
            reasons.append(f"max_generations ({s.max_generations})")
        if s.max_time is not None and elapsed >= s.max_time:
            reasons.append(f"max_time ({s.max_time:g} s)")
        return reasons

    def run(self, evaluate: Evaluate, *, on_generation: Callable[[GenerationRecord], None] | None = None,
            should_stop: Callable[[], bool] | None = None, report: bool = True,
            landscape: Mapping | None = None) -> OptimizationResult:
        """Run generations until a limit, the search's own stop or ``should_stop``;
        checkpoint after each; then (unless stopped) the held-out validation through
        ``evaluate.held_out``; return (and with ``report`` write) the result."""
        s, st = self.settings, self.state
        stop = should_stop or (lambda: False)
        t0, elapsed0 = time.monotonic(), st.elapsed
        cancelled = False
        while True:
            elapsed = elapsed0 + time.monotonic() - t0
            reasons = self._limits(elapsed) + self.search.stop()
            if reasons:
                break
            if stop():
                cancelled = True
                break
            generation = st.generations
            seed = generation_seed(s.seed, generation)
            sigma, mean = self.search.sigma, self.search.mean()
            xs = self.search.ask()
            candidates = [Candidate(st.evaluations + i, generation, [float(v) for v in x],
                                    parameters_of(s.experiment, x), seed) for i, x in enumerate(xs)]
            results = evaluate(candidates, stop)
            if len(results) != len(candidates):
                raise RuntimeError(f"evaluator returned {len(results)} results for {len(candidates)} candidates")
            if stop() or any(r.cancelled for r in results):
                cancelled = True  # a partial generation is discarded; resuming re-runs it
                break
            if all(r.error for r in results) and not any(not c.error for c in st.candidates):
                raise RuntimeError(f"no candidate could be evaluated; first error: {results[0].error}")
            scores = [score(r, s.minrad.samples, s.minrad.iterations, s.tie_break) for r in results]
            self.search.tell(xs, scores)
            record = st.add_generation(
                generation, [CandidateRecord.of(c, r, sc) for c, r, sc in zip(candidates, results, scores, strict=True)],
                seed=seed, sigma=sigma, mean_x=None if mean is None else [float(v) for v in mean],
                mean_parameters=None if mean is None else parameters_of(s.experiment, mean),
                elapsed=elapsed0 + time.monotonic() - t0)
            checkpoint.save(self.run_dir, s, st)
            if on_generation is not None:
                on_generation(record)
        if cancelled:
            reasons = ["cancelled"]
        st.elapsed = elapsed0 + time.monotonic() - t0
        if not cancelled and s.validation.top > 0 and st.candidates:
            cancelled = not self.validate(evaluate, stop)
            if cancelled:
                reasons = reasons + ["cancelled during the held-out validation"]
        result = self.result(reasons, cancelled)
        if report:
            write_report(result, self.run_dir, landscape=landscape)
        return result

    def validate(self, evaluate: Evaluate, should_stop: Callable[[], bool]) -> bool:
        """Measure the held-out runs the validation still needs (:mod:`.validation`) through
        ``evaluate.held_out``, logged beside the candidates' logs; checkpoint them; False if
        stopped first."""
        s = self.settings
        held_out = s.validation.minrad(s.minrad, s.seed)

        def log(experiment: Experiment):
            if held_out.log_mode == "off":
                return None
            return optimization_log(experiment, self.run_dir / "held-out", s.seed, held_out.log_mode, self.command,
                                    kind="held-out")

        finished = measure(s, self.state, evaluate.held_out(held_out, log), should_stop)
        checkpoint.save(self.run_dir, s, self.state)
        return finished

    def result(self, stop_reasons: list[str] | None = None, cancelled: bool = False) -> OptimizationResult:
        """The result of the run so far."""
        s, st = self.settings, self.state
        mean = None
        if isinstance(self.search, CmaesSearch):
            m = self.search.mean()
            mean = SearchMean([float(v) for v in m], parameters_of(s.experiment, m), self.search.sigma)
        warnings = sorted({w for c in st.candidates for w in c.warnings})
        landscape = grid_landscape(self.search, st.candidates, s.experiment) if isinstance(self.search, GridSearch) \
            else None
        return OptimizationResult(
            experiment=s.experiment.name, method=s.method, parameter_names=s.experiment.parameters.names,
            best=st.best(), mean=mean, evaluations=st.evaluations, generations=st.generations,
            simulations=st.simulations, history=list(st.history), candidates=list(st.candidates),
            stop_reasons=list(stop_reasons or []), cancelled=cancelled, elapsed=st.elapsed, settings=s,
            run_dir=str(self.run_dir), landscape=landscape, warnings=warnings,
            validation=validation_of(s, st))

    def pool_evaluator(self, pool: EvaluationPool, on_trial=None) -> PoolEvaluator | MinimumEvaluator:
        """The evaluator through ``pool``, logging candidates under the run directory (with
        several experiments one log per experiment, the score their minimum)."""
        s = self.settings

        def evaluator(experiment: Experiment) -> PoolEvaluator:
            log = None
            if s.minrad.log_mode != "off":
                log = optimization_log(experiment, self.run_dir, s.seed, s.minrad.log_mode, self.command)
            return PoolEvaluator(experiment, pool, s.minrad, log=log, on_trial=on_trial)

        if not s.also:
            return evaluator(s.experiment)
        return MinimumEvaluator({e.name: evaluator(e) for e in s.experiments})


def optimize_experiment(experiment: str | Experiment, pool: EvaluationPool, *, out: str | Path | None = None,
                        resume: str | Path | None = None, on_generation=None, should_stop=None, on_trial=None,
                        report: bool = True, landscape: Mapping | None = None, command: str = "",
                        **fields) -> OptimizationResult:
    """Validate, run through ``pool`` and report in one call (``fields`` as for
    :func:`resolve_optimize`; with ``resume`` only the limits budget, max_generations and
    max_time and the ``validate_*`` settings may be given)."""
    opt = Optimization.from_request(experiment, resume=resume, out=out, command=command, **fields)
    return opt.run(opt.pool_evaluator(pool, on_trial=on_trial), on_generation=on_generation,
                   should_stop=should_stop, report=report, landscape=landscape)
