"""What a minRad run found, and how sure it is of each end.

The upper end is certified: a failing disturbance was simulated at ``|u| = radius_upper``
(``closest_failure``, in physical units; ``critical_direction`` is its unit direction), so
``R* <= radius_upper``. The lower end is statistical: ``lower_samples`` iid uniform points on
``|u| = radius`` all recovered, so the failing fraction of that sphere is below
``failure_fraction_bound`` with ``confidence`` (Clopper-Pearson). It is never a proof that
``R* >= radius``: a failing cap thinner than that can hide between the two.

A strategy says what it found as an :class:`Outcome` (both ends, how sure, why it stopped);
:meth:`MinRadResult.of_run` adds what the engine counted and what the settings were, in one
place for every strategy.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..evaluation.trials import system_warnings
from ..model.records import IterationRecord
from .confidence import ProfileRow, profile_of


@dataclass
class Outcome:
    """What a strategy found (normalised units): the lower end ``radius`` (its ``lower_samples``
    uniform samples all recovered; ``bound`` their failing fraction's bound), the upper end
    ``radius_upper`` and the failing point there (``closest``, None: none failed; ``closest_norm``
    its norm), its own ``warnings``, whether it was ``cancelled``, whether the undisturbed system
    recovered, and (critical) how the refinement ended and the simulations per phase."""

    radius: float
    radius_upper: float
    closest: np.ndarray | None = None
    closest_norm: float | None = None
    bound: float | None = None
    lower_samples: int = 0
    warnings: list[str] = field(default_factory=list)
    cancelled: bool = False
    origin_recovered: bool = True
    refinement: str = ""
    phase_simulations: dict[str, int] = field(default_factory=dict)


@dataclass
class MinRadResult:
    """The estimate (normalised units; see the module docstring).

    ``radius_upper`` (R_hi) is the norm of the closest simulated failure (``max_radius`` when
    none failed: then nothing is certified); ``radius`` (R_lo) the largest tested sphere below
    it whose ``lower_samples`` uniform samples all recovered; ``failure_fraction_bound`` bounds
    that sphere's failing fraction with ``confidence`` (``None`` when no sphere passed).
    ``profile`` is p(r): every uniformly sampled sphere's failing fraction with an interval.
    ``phase_simulations`` counts simulations per step of the run; ``refinement`` says how the
    refinement of the closest failure ended (critical strategy: ``converged``, ``stalled``,
    ``budget``; empty for the other strategies).
    """

    radius: float
    radius_upper: float
    resolution: float
    history: list[IterationRecord]
    simulations: int
    simulations_total: int
    closest_failure: np.ndarray | None
    closest_failure_normalized: np.ndarray | None
    closest_failure_norm: float | None
    failure_fraction_bound: float | None
    confidence: float
    warnings: list[str]
    cancelled: bool
    strategy: str
    seed: int
    samples: int
    iterations: int
    max_radius: float
    dimension_names: list[str] = field(default_factory=list)
    origin_recovered: bool = True
    log_path: str | None = None  # the run's MCAP log, when one was written (MinRadRun)
    lower_samples: int = 0
    profile: list[ProfileRow] = field(default_factory=list)
    phase_simulations: dict[str, int] = field(default_factory=dict)
    refinement: str = ""
    attractor_warnings: list[str] = field(default_factory=list)  # what the system found wrong with its attractor

    @classmethod
    def of_run(cls, outcome: Outcome, session, settings) -> MinRadResult:
        """The result of a run: the strategy's ``outcome``, what its
        :class:`~.session.Session` counted and recorded, and the ``settings`` it ran with; the
        warnings the system attached to its trials come first."""
        space, closest = session.space, outcome.closest
        attractor = system_warnings(session.results)
        return cls(
            radius=float(outcome.radius), radius_upper=float(outcome.radius_upper), resolution=settings.resolution,
            history=session.history, simulations=session.simulations, simulations_total=session.executed,
            closest_failure=None if closest is None else space.to_physical(closest),
            closest_failure_normalized=None if closest is None else closest.copy(),
            closest_failure_norm=outcome.closest_norm, failure_fraction_bound=outcome.bound,
            confidence=settings.confidence,
            warnings=[w for w in attractor if w not in outcome.warnings] + outcome.warnings,
            cancelled=outcome.cancelled, strategy=settings.strategy, seed=settings.seed, samples=settings.samples,
            iterations=settings.iterations, max_radius=settings.max_radius, dimension_names=space.names,
            origin_recovered=outcome.origin_recovered, lower_samples=outcome.lower_samples,
            profile=profile_of(session.spheres, settings.confidence), phase_simulations=outcome.phase_simulations,
            refinement=outcome.refinement, attractor_warnings=attractor)

    @property
    def certified(self) -> bool:
        """True when a failure was simulated: ``R* <= radius_upper`` is then a fact."""
        return self.closest_failure_norm is not None

    @property
    def critical_direction(self) -> np.ndarray | None:
        """The unit direction (normalised space) of the closest failure."""
        u = self.closest_failure_normalized
        if u is None or not np.linalg.norm(u) > 0:
            return None
        return u / np.linalg.norm(u)

    def summary_fields(self, experiment: str) -> dict:
        """The fields of a ``robustness_interfaces/MinRadSummary`` message (the log's ``/summary``)."""
        def vector(v):
            return [] if v is None else [float(x) for x in v]

        return {
            "experiment": experiment, "strategy": self.strategy, "seed": int(self.seed), "cancelled": self.cancelled,
            "certified": self.certified, "radius_upper": float(self.radius_upper),
            "dimension_names": list(self.dimension_names), "closest_failure": vector(self.closest_failure),
            "closest_failure_normalized": vector(self.closest_failure_normalized),
            "critical_direction": vector(self.critical_direction), "radius_lower": float(self.radius),
            "lower_samples": int(self.lower_samples),
            "failure_fraction_bound": 1.0 if self.failure_fraction_bound is None else float(self.failure_fraction_bound),
            "confidence": float(self.confidence), "resolution": float(self.resolution), "refinement": self.refinement,
            "simulations": int(self.simulations),
            "profile_radius": [r.radius for r in self.profile], "profile_samples": [r.samples for r in self.profile],
            "profile_failures": [r.failures for r in self.profile], "profile_low": [r.p_low for r in self.profile],
            "profile_high": [r.p_high for r in self.profile], "warnings": list(self.warnings),
            "attractor_warnings": list(self.attractor_warnings),
        }

    def to_dict(self) -> dict:
        """JSON-ready (lists instead of arrays)."""
        out = asdict(self)
        for key in ("closest_failure", "closest_failure_normalized", "critical_direction"):
            value = getattr(self, key)
            out[key] = None if value is None else [float(v) for v in value]
        out["certified"] = self.certified
        return out
