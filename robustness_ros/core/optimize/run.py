"""Design optimisation: maximise the robustness R*(p) over an experiment's parameter space P.

The search works in normalised P = [0, 1]^m (:mod:`.optimize_search`: grid or pycma's
CMA-ES); each generation's candidates are handed together to an *evaluator*
(:mod:`.optimize_eval`): :class:`~.optimize_eval.PoolEvaluator` runs minRad through the
caller's pool, the ROS optimizer node sends MinRad goals. Every candidate of generation
``g`` gets the same minRad seed :func:`generation_seed` (common random numbers: within a
generation the designs are compared on the same sphere points).

    opt = Optimization.create(resolve_optimize("ellipsoid", method="cmaes", budget=40))
    result = opt.run(PoolEvaluator(...))            # or optimize_experiment("ellipsoid", pool)

Budget and limits: at most ``budget`` evaluations (CMA-ES runs whole generations while one
more fits; a grid must fit in the budget), ``max_generations``, ``max_time`` seconds of
wall time (checked between generations), ``should_stop`` (cancel: the generation in
progress is discarded). A design whose evaluation raises (its system finds no attractor)
scores R* = 0 with a warning; if no candidate at all could be evaluated the run raises. After every generation the run directory gets a checkpoint
(:mod:`.optimize_checkpoint`); :meth:`Optimization.resume` continues an interrupted run and
gives the same result as an uninterrupted one with the same seed. The result names the
best evaluated candidate and (CMA-ES) the distribution mean; :func:`write_report` saves
``result.json`` and the plots of :mod:`.optimize_plots`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..evaluation.contract import EvaluationPool
from ..logs.files import log_file_path
from ..minrad.settings import MinRadSettings, RequestError, request_experiment
from ..model.experiment import Experiment, parse_experiment
from . import checkpoint as checkpoint
from .evaluate import Candidate, CandidateResult, Evaluate, PoolEvaluator, optimization_log, parameters_of, score
from .search import GRID_BATCH, CmaesSearch, GridSearch, default_popsize

METHODS = ("cmaes", "grid")
DEFAULT_RUNS_DIR = "out/optimize"  # parent of run directories when none is given


def generation_seed(seed: int, generation: int) -> int:
    """The minRad seed of every candidate of ``generation`` (derived, so CRN within a
    generation and fresh sphere points across generations)."""
    return int(np.random.SeedSequence([int(seed), int(generation)]).generate_state(1)[0] & 0x7FFFFFFF)


# ---------------------------------------------------------------------------
# settings


@dataclass(frozen=True)
class OptimizeSettings:
    """A complete, validated optimisation request (see :func:`resolve_optimize`)."""

    experiment: Experiment
    method: str
    budget: int
    resolution: tuple[int, ...]
    sigma0: float
    popsize: int | None
    samples: int
    iterations: int
    seed: int
    max_generations: int | None = None
    max_time: float | None = None
    log_mode: str = "off"
    tie_break: bool = False
    cma_options: dict | None = None  # extra pycma options (JSON values), e.g. {"tolflatfitness": 1}

    @property
    def x0(self) -> np.ndarray:
        """The experiment's default design in normalised P (where CMA-ES starts)."""
        space = self.experiment.parameters
        return space.to_normalized([p.default for p in space.parameters])

    def to_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "experiment"}
        out["resolution"] = list(self.resolution)
        out["experiment"] = self.experiment.name
        out["experiment_raw"] = self.experiment.raw
        out["experiment_source"] = self.experiment.source
        return out

    @classmethod
    def from_dict(cls, doc: Mapping) -> OptimizeSettings:
        doc = dict(doc)
        experiment = parse_experiment(doc.pop("experiment_raw"), source=doc.pop("experiment_source", ""))
        doc.pop("experiment")
        doc["resolution"] = tuple(doc["resolution"])
        return cls(experiment=experiment, **doc)


RESUME_LIMITS = ("budget", "max_generations", "max_time")  # what a resumed run may change


def _positive_int(value, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise RequestError(name, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _seconds(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 or not math.isfinite(value):
        raise RequestError(name, f"must be a positive number of seconds, got {value!r}")
    return float(value)


def _resolution(value, dim: int) -> tuple[int, ...]:
    if isinstance(value, (list, tuple)):
        if len(value) != dim:
            raise RequestError("resolution", f"has {len(value)} entries for {dim} parameters")
        return tuple(_positive_int(v, "resolution") for v in value)
    return (_positive_int(value, "resolution"),) * dim


def resolve_optimize(
    experiment: str | Experiment, *, method: str | None = None, budget: int | None = None,
    resolution: int | Sequence[int] | None = None, sigma0: float | None = None, popsize: int | None = None,
    samples: int | None = None, iterations: int | None = None, seed: int | None = None,
    max_generations: int | None = None, max_time: float | None = None, log_mode: str | None = None,
    tie_break: bool = False, cma_options: Mapping[str, Any] | None = None,
) -> OptimizeSettings:
    """Validate a request; ``None`` fields take the experiment's ``optimize``/``minrad``/``log``
    defaults. Raises :class:`RequestError` naming the first invalid field."""
    exp = request_experiment(experiment)
    mr = MinRadSettings.for_experiment(exp, samples=samples, iterations=iterations, log_mode=log_mode)
    dim = exp.parameters.dim
    if dim == 0:
        raise RequestError("experiment", f"{exp.name} has no design parameters (its parameters section is empty)")
    cfg = exp.optimize
    method = method or cfg.method
    if method not in METHODS:
        raise RequestError("method", f"{method!r} is not one of {list(METHODS)}")
    budget = _positive_int(cfg.budget if budget is None else budget, "budget")
    resolution = _resolution(cfg.resolution if resolution is None else resolution, dim)
    sigma0 = cfg.sigma0 if sigma0 is None else sigma0
    if isinstance(sigma0, bool) or not isinstance(sigma0, (int, float)) or not (0 < sigma0 <= 1):
        raise RequestError("sigma0", f"must be a number in (0, 1] (normalised P), got {sigma0!r}")
    popsize = cfg.popsize if popsize is None else _positive_int(popsize, "popsize", 2)
    seed = cfg.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise RequestError("seed", f"must be an integer >= 0, got {seed!r}")
    if max_generations is not None:
        max_generations = _positive_int(max_generations, "max_generations")
    if max_time is not None:
        max_time = _seconds(max_time, "max_time")
    if method == "grid":
        nodes = int(np.prod(resolution))
        if nodes > budget:
            raise RequestError("resolution", f"{' x '.join(map(str, resolution))} = {nodes} grid points exceed "
                                             f"the budget of {budget} evaluations")
    else:
        lam = popsize or default_popsize(dim)
        if budget < lam:
            raise RequestError("budget", f"{budget} evaluations is less than one CMA-ES generation "
                                         f"(popsize {lam}); raise budget or lower popsize")
    return OptimizeSettings(exp, method, budget, resolution, float(sigma0), popsize, mr.samples, mr.iterations,
                            int(seed), max_generations, max_time, mr.log_mode,
                            bool(tie_break), None if cma_options is None else dict(cma_options))


# ---------------------------------------------------------------------------
# records


@dataclass
class GenerationRecord:
    """One finished generation: how it was sampled, what it found, the best so far."""

    generation: int
    evaluations: int              # cumulative
    seed: int                     # minRad seed of its candidates
    sigma: float                  # step size it was sampled with (0 for a grid)
    mean_x: list[float] | None    # distribution mean it was sampled from (None for a grid)
    mean_parameters: dict[str, float] | None  # the same in physical units
    generation_best_radius: float
    generation_mean_radius: float
    best_radius: float            # best evaluated candidate so far
    best_radius_upper: float
    best_parameters: dict[str, float]
    best_index: int
    simulations: int              # cumulative
    elapsed: float                # s of wall time, cumulative over resumed sessions


@dataclass
class OptimizationResult:
    """The outcome: the best evaluated candidate, the CMA-ES mean, the history."""

    experiment: str
    method: str
    parameter_names: list[str]
    best: dict[str, Any] | None   # the candidate record with the highest score
    mean: dict[str, Any] | None   # {"x", "parameters", "sigma"}: CMA-ES distribution after the last generation
    evaluations: int
    generations: int
    simulations: int
    history: list[GenerationRecord]
    candidates: list[dict[str, Any]]
    stop_reasons: list[str]
    cancelled: bool
    elapsed: float
    settings: dict[str, Any]
    run_dir: str = ""
    report_path: str = ""
    plots: dict[str, str] = field(default_factory=dict)
    landscape: dict[str, Any] | None = None  # grid: axes (physical) and radii in grid order
    warnings: list[str] = field(default_factory=list)

    @property
    def best_parameters(self) -> dict[str, float]:
        return dict(self.best["parameters"]) if self.best else {}

    @property
    def best_radius(self) -> float:
        return float(self.best["radius"]) if self.best else float("nan")

    @property
    def best_radius_upper(self) -> float:
        return float(self.best["radius_upper"]) if self.best else float("nan")

    @property
    def mean_parameters(self) -> dict[str, float]:
        return dict(self.mean["parameters"]) if self.mean else {}

    def to_dict(self) -> dict:
        out = asdict(self)
        out["settings"] = {k: v for k, v in self.settings.items() if k != "experiment_raw"}
        return out


def _landscape(search: GridSearch, candidates: list[dict], experiment: Experiment) -> dict:
    space = experiment.parameters
    axes = [space.parameters[i].lower + a * (space.parameters[i].upper - space.parameters[i].lower)
            for i, a in enumerate(search.axes)]
    done = {c["index"]: c for c in candidates}
    first = min(done) if done else 0
    radius = [done[first + i]["radius"] if first + i in done else None for i in range(search.size)]
    upper = [done[first + i]["radius_upper"] if first + i in done else None for i in range(search.size)]
    return {"names": space.names, "resolution": list(search.resolution), "axes": [a.tolist() for a in axes],
            "radius": radius, "radius_upper": upper}


# ---------------------------------------------------------------------------
# the run


class Optimization:
    """A validated optimisation bound to its run directory (checkpoints, report, logs)."""

    def __init__(self, settings: OptimizeSettings, run_dir: str | Path, state: dict | None = None,
                 search=None, command: str = ""):
        self.settings = settings
        self.run_dir = Path(run_dir)
        self.command = command
        self.state = state or {"settings": settings.to_dict(), "generations": 0, "evaluations": 0,
                               "simulations": 0, "elapsed": 0.0, "candidates": [], "history": []}
        self.search = search if search is not None else self._new_search()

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
                     **fields) -> Optimization:
        """A new run of a request (``fields`` as for :func:`resolve_optimize`), or with
        ``resume`` the saved run continued; then only the limits (:data:`RESUME_LIMITS`) may be
        given, and an ``experiment`` named too must be the run's."""
        if resume is None:
            return cls.create(resolve_optimize(experiment, **fields), out, parent=parent, command=command)
        extra = sorted(set(fields) - set(RESUME_LIMITS))
        if extra:
            raise RequestError(extra[0], f"cannot be changed when resuming a run (only {', '.join(RESUME_LIMITS)} can)")
        opt = cls.resume(resume, command=command, **fields)
        if experiment and experiment not in (opt.settings.experiment.name, opt.settings.experiment.source):
            raise RequestError("experiment", f"{experiment!r} is not the resumed run's experiment "
                                             f"{opt.settings.experiment.name!r}")
        return opt

    @classmethod
    def resume(cls, run_dir: str | Path, *, budget: int | None = None, max_generations: int | None = None,
               max_time: float | None = None, command: str = "") -> Optimization:
        """Continue the run saved in ``run_dir``; the limits may be raised (e.g. a larger budget)."""
        try:
            state, search = checkpoint.load(run_dir)
        except checkpoint.CheckpointError as exc:
            raise RequestError("resume", str(exc)) from None
        doc = dict(state["settings"])
        if budget is not None:
            doc["budget"] = _positive_int(budget, "budget")
        if max_generations is not None:
            doc["max_generations"] = _positive_int(max_generations, "max_generations")
        if max_time is not None:
            doc["max_time"] = _seconds(max_time, "max_time")
        settings = OptimizeSettings.from_dict(doc)
        if isinstance(search, CmaesSearch):
            search.es.opts["maxfevals"] = settings.budget
        state["settings"] = settings.to_dict()
        return cls(settings, run_dir, state, search, command)

    def _new_search(self):
        s = self.settings
        if s.method == "grid":
            return GridSearch(list(s.resolution), s.x0, batch=s.popsize or GRID_BATCH)
        return CmaesSearch(s.x0, s.sigma0, s.seed, popsize=s.popsize, maxfevals=s.budget, options=s.cma_options)

    def _limits(self, elapsed: float) -> list[str]:
        s, st = self.settings, self.state
        reasons = []
        size = self.search.next_size
        if size and st["evaluations"] + size > s.budget:
            reasons.append(f"budget ({st['evaluations']} of {s.budget} evaluations used)")
        if s.max_generations is not None and st["generations"] >= s.max_generations:
            reasons.append(f"max_generations ({s.max_generations})")
        if s.max_time is not None and elapsed >= s.max_time:
            reasons.append(f"max_time ({s.max_time:g} s)")
        return reasons

    def run(self, evaluate: Evaluate, *, on_generation: Callable[[GenerationRecord], None] | None = None,
            should_stop: Callable[[], bool] | None = None, report: bool = True,
            landscape: Mapping | None = None) -> OptimizationResult:
        """Run generations until a limit, the search's own stop or ``should_stop``;
        checkpoint after each; return (and with ``report`` write) the result."""
        s, st = self.settings, self.state
        stop = should_stop or (lambda: False)
        t0, elapsed0 = time.monotonic(), float(st["elapsed"])
        cancelled = False
        while True:
            elapsed = elapsed0 + time.monotonic() - t0
            reasons = self._limits(elapsed) + self.search.stop()
            if reasons:
                break
            if stop():
                cancelled = True
                break
            generation = st["generations"]
            seed = generation_seed(s.seed, generation)
            sigma, mean = self.search.sigma, self.search.mean()
            xs = self.search.ask()
            candidates = [Candidate(st["evaluations"] + i, generation, [float(v) for v in x],
                                    parameters_of(s.experiment, x), seed) for i, x in enumerate(xs)]
            results = evaluate(candidates, stop)
            if len(results) != len(candidates):
                raise RuntimeError(f"evaluator returned {len(results)} results for {len(candidates)} candidates")
            if stop() or any(r.cancelled for r in results):
                cancelled = True  # a partial generation is discarded; resuming re-runs it
                break
            if all(r.error for r in results) and not any(not c.get("error") for c in st["candidates"]):
                raise RuntimeError(f"no candidate could be evaluated; first error: {results[0].error}")
            scores = [score(r, s.samples, s.iterations, s.tie_break) for r in results]
            self.search.tell(xs, scores)
            self._record(generation, seed, sigma, mean, candidates, results, scores, elapsed0 + time.monotonic() - t0)
            checkpoint.save(self.run_dir, st, self.search)
            if on_generation is not None:
                on_generation(GenerationRecord(**st["history"][-1]))
        if cancelled:
            reasons = ["cancelled"]
        st["elapsed"] = elapsed0 + time.monotonic() - t0
        result = self.result(reasons, cancelled)
        if report:
            write_report(result, self.run_dir, landscape=landscape)
        return result

    def _record(self, generation, seed, sigma, mean, candidates, results, scores, elapsed) -> None:
        st = self.state
        for c, r, sc in zip(candidates, results, scores, strict=True):
            st["candidates"].append({**asdict(c), **r.to_dict(), "score": sc})
        st["evaluations"] += len(candidates)
        st["simulations"] += sum(r.simulations for r in results)
        st["generations"] = generation + 1
        st["elapsed"] = elapsed
        best = self._best()
        radii = [r.radius for r in results]
        st["history"].append(asdict(GenerationRecord(
            generation=generation, evaluations=st["evaluations"], seed=seed, sigma=float(sigma),
            mean_x=None if mean is None else [float(v) for v in mean],
            mean_parameters=None if mean is None else parameters_of(self.settings.experiment, mean),
            generation_best_radius=float(max(radii)), generation_mean_radius=float(np.mean(radii)),
            best_radius=best["radius"], best_radius_upper=best["radius_upper"], best_parameters=best["parameters"],
            best_index=best["index"], simulations=st["simulations"], elapsed=elapsed)))

    def _best(self) -> dict | None:
        cands = self.state["candidates"]
        return max(cands, key=lambda c: (c["score"], -c["index"])) if cands else None

    def result(self, stop_reasons: list[str] | None = None, cancelled: bool = False) -> OptimizationResult:
        s, st = self.settings, self.state
        mean = None
        if isinstance(self.search, CmaesSearch):
            m = self.search.mean()
            mean = {"x": [float(v) for v in m], "parameters": parameters_of(s.experiment, m),
                    "sigma": self.search.sigma}
        warnings = sorted({w for c in st["candidates"] for w in c.get("warnings", [])})
        return OptimizationResult(
            experiment=s.experiment.name, method=s.method, parameter_names=s.experiment.parameters.names,
            best=self._best(), mean=mean, evaluations=st["evaluations"], generations=st["generations"],
            simulations=st["simulations"], history=[GenerationRecord(**h) for h in st["history"]],
            candidates=list(st["candidates"]), stop_reasons=list(stop_reasons or []), cancelled=cancelled,
            elapsed=float(st["elapsed"]), settings=st["settings"], run_dir=str(self.run_dir),
            landscape=_landscape(self.search, st["candidates"], s.experiment) if isinstance(self.search, GridSearch)
            else None, warnings=warnings)

    def pool_evaluator(self, pool: EvaluationPool, on_trial=None) -> PoolEvaluator:
        """The evaluator through ``pool``, logging candidates under the run directory."""
        s = self.settings
        log = None
        if s.log_mode != "off":
            log = optimization_log(s.experiment, self.run_dir, s.seed, s.log_mode, self.command)
        return PoolEvaluator(s.experiment, pool, samples=s.samples, iterations=s.iterations, log=log,
                             on_trial=on_trial)


def write_report(result: OptimizationResult, run_dir: str | Path, landscape: Mapping | None = None) -> Path:
    """``result.json`` plus the plots (convergence; landscape for a 1-/2-D grid; the CMA-ES
    path for 2-D P, over ``landscape`` (a grid result's landscape) when given)."""
    import json

    from . import plots as plots

    run_dir = Path(run_dir)
    result.plots = {}
    if result.history:
        result.plots["convergence"] = str(plots.plot_convergence(result, run_dir / "convergence.png"))
    if result.landscape is not None and len(result.parameter_names) <= 2 and result.evaluations:
        result.plots["landscape"] = str(plots.plot_landscape(result.landscape, run_dir / "landscape.png", result))
    if result.method == "cmaes" and len(result.parameter_names) == 2 and result.history:
        result.plots["path"] = str(plots.plot_path(result, run_dir / "path.png", landscape))
    result.report_path = str(run_dir / "result.json")
    Path(result.report_path).write_text(json.dumps(result.to_dict(), indent=1))
    return Path(result.report_path)


def optimize_experiment(experiment: str | Experiment, pool: EvaluationPool, *, out: str | Path | None = None,
                        resume: str | Path | None = None, on_generation=None, should_stop=None, on_trial=None,
                        report: bool = True, landscape: Mapping | None = None, command: str = "",
                        **fields) -> OptimizationResult:
    """Validate, run through ``pool`` and report in one call (``fields`` as for
    :func:`resolve_optimize`; with ``resume`` only the limits budget, max_generations and
    max_time may be given)."""
    opt = Optimization.from_request(experiment, resume=resume, out=out, command=command, **fields)
    return opt.run(opt.pool_evaluator(pool, on_trial=on_trial), on_generation=on_generation,
                   should_stop=should_stop, report=report, landscape=landscape)


__all__ = ["CandidateResult", "GenerationRecord", "METHODS", "RESUME_LIMITS", "Optimization", "OptimizationResult",
           "OptimizeSettings", "generation_seed", "optimize_experiment", "resolve_optimize", "write_report"]
