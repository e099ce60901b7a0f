"""The records of an optimisation run: one per evaluated candidate, one per generation, one per
held-out validation run, and the run's progress that a checkpoint saves and a resume restores.

Their ``to_dict`` forms are the ``candidates`` and ``history`` entries of ``checkpoint.json``
and ``result.json``; ``from_dict`` reads them back.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from .evaluate import Candidate, CandidateResult


@dataclass
class CandidateRecord:
    """One evaluated candidate: the design (:class:`Candidate`), its robustness
    (:class:`CandidateResult`) and the ``score`` the search was told."""

    index: int
    generation: int
    x: list[float]                 # normalised P
    parameters: dict[str, float]   # physical units
    seed: int                      # minRad seed (common to the generation)
    radius: float
    radius_upper: float
    resolution: float
    simulations: int
    cancelled: bool = False
    log_path: str = ""
    warnings: list[str] = field(default_factory=list)
    error: str = ""                # the design could not be evaluated: scored R* = 0
    invalid: str = ""              # its attractor is not the expected one: scored R* = 0
    parts: dict[str, list[float]] = field(default_factory=dict)  # several experiments: name -> [radius, upper]
    score: float = 0.0

    @classmethod
    def of(cls, candidate: Candidate, result: CandidateResult, score: float) -> CandidateRecord:
        return cls(**asdict(candidate), **asdict(result), score=score)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping) -> CandidateRecord:
        return cls(**doc)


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

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping) -> GenerationRecord:
        return cls(**doc)


@dataclass
class HeldOutRun:
    """One held-out measurement of a design (:mod:`.validation`): R* in ``[radius,
    radius_upper]`` at ``seed`` with ``samples`` and ``iterations`` (radius 0 when the design
    could not be evaluated, ``error``, or settled on another attractor, ``invalid``)."""

    x: list[float]
    parameters: dict[str, float]
    seed: int
    samples: int
    iterations: int
    radius: float
    radius_upper: float
    simulations: int
    log_path: str = ""
    error: str = ""
    invalid: str = ""
    parts: dict[str, list[float]] = field(default_factory=dict)  # several experiments: name -> [radius, upper]

    def key(self) -> tuple:
        return tuple(self.x), self.seed, self.samples, self.iterations

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: Mapping) -> HeldOutRun:
        return cls(**doc)


@dataclass
class OptimizationState:
    """How far a run got: counters, every evaluated candidate and every generation."""

    generations: int = 0
    evaluations: int = 0
    simulations: int = 0
    elapsed: float = 0.0          # s of wall time, cumulative over resumed sessions
    candidates: list[CandidateRecord] = field(default_factory=list)
    history: list[GenerationRecord] = field(default_factory=list)
    held_out: list[HeldOutRun] = field(default_factory=list)  # validation runs so far (reused on resume)

    def best(self) -> CandidateRecord | None:
        """The candidate with the highest score (the earliest of equal ones)."""
        return max(self.candidates, key=lambda c: (c.score, -c.index)) if self.candidates else None

    def add_generation(self, generation: int, records: Sequence[CandidateRecord], *, seed: int, sigma: float,
                       mean_x: list[float] | None, mean_parameters: dict[str, float] | None,
                       elapsed: float) -> GenerationRecord:
        """Count generation ``generation``'s evaluated candidates in and return its record."""
        self.candidates.extend(records)
        self.evaluations += len(records)
        self.simulations += sum(r.simulations for r in records)
        self.generations = generation + 1
        self.elapsed = elapsed
        best = self.best()
        radii = [r.radius for r in records]
        record = GenerationRecord(
            generation=generation, evaluations=self.evaluations, seed=seed, sigma=float(sigma),
            mean_x=mean_x, mean_parameters=mean_parameters, generation_best_radius=float(max(radii)),
            generation_mean_radius=float(np.mean(radii)), best_radius=best.radius,
            best_radius_upper=best.radius_upper, best_parameters=dict(best.parameters), best_index=best.index,
            simulations=self.simulations, elapsed=elapsed)
        self.history.append(record)
        return record

    def to_dict(self) -> dict:
        return {"generations": self.generations, "evaluations": self.evaluations, "simulations": self.simulations,
                "elapsed": self.elapsed, "candidates": [c.to_dict() for c in self.candidates],
                "history": [h.to_dict() for h in self.history], "held_out": [r.to_dict() for r in self.held_out]}

    @classmethod
    def from_dict(cls, doc: Mapping) -> OptimizationState:
        return cls(int(doc["generations"]), int(doc["evaluations"]), int(doc["simulations"]), float(doc["elapsed"]),
                   [CandidateRecord.from_dict(c) for c in doc["candidates"]],
                   [GenerationRecord.from_dict(h) for h in doc["history"]],
                [HeldOutRun.from_dict(r) for r in doc.get("held_out", [])])
