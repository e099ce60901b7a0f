"""Held-out validation: the best designs and the default measured again with fresh seeds.

The best candidate of an optimisation is the maximum of many noisy, quantised estimates, so
its in-run radius is optimistic (winner's curse; docs/optimization.md). At the end of a run
(and of a resumed one) the best ``validate_top`` distinct designs by in-run score and the
default design are measured again, each with the same ``validate_seeds`` seeds
(:func:`validation_seeds`: derived from the run's seed in a stream of their own, so they are
independent of every generation's seed, and the same seed gives the same numbers) and
``validate_samples`` samples per radius (:class:`~..model.validation_settings.ValidationSettings`).

Every held-out run is a candidate-like evaluation through the run's own evaluator (the pool,
or MinRad goals), logged like a candidate, and kept in the run's state
(:class:`~.records.HeldOutRun`, saved in the checkpoint), so a resumed run measures only the
designs that are new among its best. The :class:`Validation` gives per design the held-out
R* at both ends over the seeds beside its in-run score, the *recommended* design (the highest
held-out mean lower end) and its improvement over the default: per seed the paired
difference of the lower ends (same seeds, so the same sphere points), mean, min and max.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from .evaluate import Candidate, Evaluate, ShouldStop, parameters_of, score
from .records import CandidateRecord, HeldOutRun, OptimizationState
from .settings import OptimizeSettings

VALIDATION_STREAM = 0x68656C64  # "held": the seed sequence entry that keeps these seeds apart from the generations'
RANKS = ("best", "2nd", "3rd")


def validation_seeds(seed: int, count: int) -> list[int]:
    """The held-out minRad seeds of a run with ``seed``: numpy ``SeedSequence([seed,
    VALIDATION_STREAM, k])``, independent of :func:`~.run.generation_seed`'s ``[seed, g]``."""
    return [int(np.random.SeedSequence([int(seed), VALIDATION_STREAM, k]).generate_state(1)[0] & 0x7FFFFFFF)
            for k in range(int(count))]


@dataclass
class Spread:
    """A value over the held-out seeds."""

    mean: float
    min: float
    max: float

    @classmethod
    def of(cls, values: Sequence[float]) -> Spread:
        v = np.asarray(values, dtype=float)
        return cls(float(v.mean()), float(v.min()), float(v.max()))


@dataclass
class HeldOutDesign:
    """One re-measured design: its held-out R* (``radius`` the lower ends, ``radius_upper`` the
    certified upper ends, one per seed) beside its in-run bracket (None for a default design the
    run did not evaluate)."""

    label: str                     # "best", "2nd", "3rd", ..., "default"
    x: list[float]
    parameters: dict[str, float]
    is_default: bool
    candidate: int | None          # its index among the run's candidates
    in_run: float | None           # the in-run lower end (what it was ranked by)
    in_run_upper: float | None
    radius: list[float]
    radius_upper: list[float]
    simulations: int
    lower: Spread = field(init=False)
    upper: Spread = field(init=False)
    log_paths: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.lower, self.upper = Spread.of(self.radius), Spread.of(self.radius_upper)

    @property
    def optimistic(self) -> bool:
        """Its in-run radius exceeds every held-out lower end: the winner's curse showing."""
        return self.in_run is not None and self.in_run > self.lower.max

    def to_dict(self) -> dict:
        return {**asdict(self), "optimistic": self.optimistic}


@dataclass
class Validation:
    """The held-out validation of a run (module docstring)."""

    seeds: list[int]
    samples: int
    iterations: int
    resolution: float               # max_radius 2^-iterations: one held-out run's bracket
    designs: list[HeldOutDesign]
    recommended: int                # index into designs
    default: int                    # index into designs
    improvement: Spread             # recommended minus default, lower ends, paired per seed
    improvement_upper: Spread       # the same for the upper ends
    simulations: int

    @property
    def best(self) -> HeldOutDesign:
        """The in-run best design, re-measured."""
        return self.designs[0]

    def to_dict(self) -> dict:
        return {"seeds": list(self.seeds), "samples": self.samples, "iterations": self.iterations,
                "resolution": self.resolution, "designs": [d.to_dict() for d in self.designs],
                "recommended": self.recommended, "default": self.default, "improvement": asdict(self.improvement),
                "improvement_upper": asdict(self.improvement_upper), "simulations": self.simulations}


def _same(a: Sequence[float], b: Sequence[float]) -> bool:
    return len(a) == len(b) and bool(np.allclose(a, b, rtol=0.0, atol=1e-12))


def chosen_designs(settings: OptimizeSettings, state: OptimizationState) -> list[tuple[str, list[float],
                                                                                       CandidateRecord | None]]:
    """(label, normalised x, its best in-run record) of the designs to re-measure: the best
    ``validate_top`` distinct designs by in-run score, then the default unless among them."""
    ranked = sorted(state.candidates, key=lambda c: (-c.score, c.index))
    chosen: list[tuple[str, list[float], CandidateRecord | None]] = []
    for c in ranked:
        if len(chosen) >= settings.validation.top:
            break
        if not any(_same(c.x, x) for _, x, _ in chosen):
            rank = len(chosen)
            chosen.append((RANKS[rank] if rank < len(RANKS) else f"{rank + 1}th", list(c.x), c))
    x0 = [float(v) for v in settings.x0]
    if not any(_same(x, x0) for _, x, _ in chosen):
        record = next((c for c in ranked if _same(c.x, x0)), None)
        chosen.append(("default", x0, record))
    return chosen


def held_out_runs(settings: OptimizeSettings, state: OptimizationState) -> list[HeldOutRun]:
    """Every held-out run the validation needs (measured or not), design by design."""
    v = settings.validation
    runs = []
    for _, x, _ in chosen_designs(settings, state):
        for seed in validation_seeds(settings.seed, v.seeds):
            runs.append(HeldOutRun(x, parameters_of(settings.experiment, x), seed, v.samples, v.iterations,
                                   0.0, 0.0, 0))
    return runs


def measure(settings: OptimizeSettings, state: OptimizationState, evaluate: Evaluate,
            should_stop: ShouldStop) -> bool:
    """Run the held-out runs not measured yet through ``evaluate`` (an evaluator with the
    held-out minRad settings), a generation's worth at a time, and keep them in ``state``;
    False if stopped first (the runs that finished are kept)."""
    done = {r.key() for r in state.held_out}
    todo = [r for r in held_out_runs(settings, state) if r.key() not in done]
    if not todo:
        return True
    first = len(state.held_out)
    candidates = [Candidate(first + i, -1, r.x, r.parameters, r.seed) for i, r in enumerate(todo)]
    batch = settings.in_flight  # no more at once than a generation (a minrad server's goal limit admitted that)
    for start in range(0, len(todo), batch):
        if should_stop():
            return False
        results = evaluate(candidates[start:start + batch], should_stop)
        for run, result in zip(todo[start:start + batch], results, strict=True):
            if result.cancelled:
                continue
            run.radius = score(result, run.samples, run.iterations)  # 0 for a design that cannot be evaluated
            run.radius_upper = 0.0 if result.error or result.invalid else float(result.radius_upper)
            run.simulations, run.log_path = int(result.simulations), result.log_path
            run.error, run.invalid, run.parts = result.error, result.invalid, dict(result.parts)
            state.held_out.append(run)
        if any(r.cancelled for r in results):
            return False
    return not should_stop()


def validation_of(settings: OptimizeSettings, state: OptimizationState) -> Validation | None:
    """The validation from the held-out runs in ``state``; None when validation is off, the
    run has no candidate yet, or a needed run is missing (stopped before it finished)."""
    v = settings.validation
    if v.top == 0 or not state.candidates:
        return None
    measured = {r.key(): r for r in state.held_out}
    seeds = validation_seeds(settings.seed, v.seeds)
    designs = []
    for label, x, record in chosen_designs(settings, state):
        runs = [measured.get((tuple(x), seed, v.samples, v.iterations)) for seed in seeds]
        if any(r is None for r in runs):
            return None
        is_default = _same(x, [float(c) for c in settings.x0])
        designs.append(HeldOutDesign(
            label if label == "default" or not is_default else f"{label} (default)", list(x),
            parameters_of(settings.experiment, x), is_default, None if record is None else record.index,
            None if record is None else float(record.radius), None if record is None else float(record.radius_upper),
            [r.radius for r in runs], [r.radius_upper for r in runs], sum(r.simulations for r in runs),
            log_paths=[r.log_path for r in runs if r.log_path],
            errors=sorted({r.error or r.invalid for r in runs if r.error or r.invalid})))
    default = next(i for i, d in enumerate(designs) if d.is_default)
    recommended = max(range(len(designs)), key=lambda i: (designs[i].lower.mean, designs[i].upper.mean, -i))
    rec, dflt = designs[recommended], designs[default]
    return Validation(
        seeds, v.samples, v.iterations, settings.minrad.max_radius * 2.0 ** -v.iterations, designs, recommended,
        default, Spread.of(np.subtract(rec.radius, dflt.radius)),
        Spread.of(np.subtract(rec.radius_upper, dflt.radius_upper)), sum(d.simulations for d in designs))
