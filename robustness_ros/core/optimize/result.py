"""What an optimisation found, and its report: ``result.json`` plus the plots.

:class:`OptimizationResult` names the best evaluated candidate, the CMA-ES distribution
mean, the per-generation history and the held-out validation (:mod:`.validation`); :func:`write_report` saves it to the run directory
with the plots of :mod:`.plots`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..model.experiment import Experiment
from .records import CandidateRecord, GenerationRecord
from .search import GridSearch
from .settings import OptimizeSettings
from .validation import Validation


@dataclass
class SearchMean:
    """The CMA-ES distribution after the last generation: its mean (normalised ``x`` and
    physical ``parameters``) and step size."""

    x: list[float]
    parameters: dict[str, float]
    sigma: float


@dataclass
class OptimizationResult:
    """The outcome: the best evaluated candidate, the CMA-ES mean, the history."""

    experiment: str
    method: str
    parameter_names: list[str]
    best: CandidateRecord | None  # the candidate with the highest score
    mean: SearchMean | None       # CMA-ES only
    evaluations: int
    generations: int
    simulations: int
    history: list[GenerationRecord]
    candidates: list[CandidateRecord]
    stop_reasons: list[str]
    cancelled: bool
    elapsed: float
    settings: OptimizeSettings
    run_dir: str = ""
    report_path: str = ""
    plots: dict[str, str] = field(default_factory=dict)
    landscape: dict[str, Any] | None = None  # grid: axes (physical) and radii in grid order
    warnings: list[str] = field(default_factory=list)
    validation: Validation | None = None  # the held-out re-measurement (None: off, or stopped before it)

    @property
    def best_parameters(self) -> dict[str, float]:
        return dict(self.best.parameters) if self.best else {}

    @property
    def best_radius(self) -> float:
        return float(self.best.radius) if self.best else float("nan")

    @property
    def best_radius_upper(self) -> float:
        return float(self.best.radius_upper) if self.best else float("nan")

    @property
    def mean_parameters(self) -> dict[str, float]:
        return dict(self.mean.parameters) if self.mean else {}

    def to_dict(self) -> dict:
        """JSON-ready, the keys of ``result.json`` (the settings without the experiment's
        document, which the checkpoint keeps)."""
        settings = self.settings.to_dict()
        settings.pop("experiment_raw")
        settings["also"] = [e.name for e in self.settings.also]
        return {"experiment": self.experiment, "method": self.method, "parameter_names": list(self.parameter_names),
                "best": None if self.best is None else self.best.to_dict(),
                "mean": None if self.mean is None else asdict(self.mean), "evaluations": self.evaluations,
                "generations": self.generations, "simulations": self.simulations,
                "history": [h.to_dict() for h in self.history], "candidates": [c.to_dict() for c in self.candidates],
                "stop_reasons": list(self.stop_reasons), "cancelled": self.cancelled, "elapsed": self.elapsed,
                "settings": settings, "run_dir": self.run_dir, "report_path": self.report_path,
                "plots": dict(self.plots), "landscape": self.landscape, "warnings": list(self.warnings),
                "validation": None if self.validation is None else self.validation.to_dict()}


def grid_landscape(search: GridSearch, candidates: list[CandidateRecord], experiment: Experiment) -> dict:
    """R* over a grid search's nodes, in grid order (None for a node not evaluated yet)."""
    space = experiment.parameters
    axes = [space.parameters[i].lower + a * (space.parameters[i].upper - space.parameters[i].lower)
            for i, a in enumerate(search.axes)]
    done = {c.index: c for c in candidates}
    first = min(done) if done else 0
    radius = [done[first + i].radius if first + i in done else None for i in range(search.size)]
    upper = [done[first + i].radius_upper if first + i in done else None for i in range(search.size)]
    return {"names": space.names, "resolution": list(search.resolution), "axes": [a.tolist() for a in axes],
            "radius": radius, "radius_upper": upper}


def write_report(result: OptimizationResult, run_dir: str | Path, landscape: Mapping | None = None) -> Path:
    """``result.json`` plus the plots (convergence; the held-out validation; landscape for a
    1-/2-D grid; the CMA-ES path for 2-D P, over ``landscape`` (a grid result's landscape)
    when given)."""
    from . import plots as plots

    run_dir = Path(run_dir)
    result.plots = {}
    if result.history:
        result.plots["convergence"] = str(plots.plot_convergence(result, run_dir / "convergence.png"))
    if result.landscape is not None and len(result.parameter_names) <= 2 and result.evaluations:
        result.plots["landscape"] = str(plots.plot_landscape(result.landscape, run_dir / "landscape.png", result))
    if result.validation is not None:
        result.plots["validation"] = str(plots.plot_validation(result, run_dir / "validation.png"))
    if result.method == "cmaes" and len(result.parameter_names) == 2 and result.history:
        result.plots["path"] = str(plots.plot_path(result, run_dir / "path.png", landscape))
    result.report_path = str(run_dir / "result.json")
    Path(result.report_path).write_text(json.dumps(result.to_dict(), indent=1))
    return Path(result.report_path)
