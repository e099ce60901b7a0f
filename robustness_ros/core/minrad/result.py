"""What a minRad run found: the bracket, its history, the closest failure and how sure it is."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..model.records import IterationRecord


@dataclass
class MinRadResult:
    """The estimate: ``R*`` lies in ``[radius, radius_upper]`` (normalised units).

    ``radius`` (= R_lo) is the largest radius whose samples all recovered;
    ``radius_upper`` the smallest radius with a failing sample (``max_radius`` when none
    failed). ``failure_fraction_bound`` bounds the failing fraction of the sphere at
    ``radius`` with ``confidence`` (Clopper-Pearson from its uniform samples; ``None`` when
    no radius was accepted).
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

    def to_dict(self) -> dict:
        """JSON-ready (lists instead of arrays)."""
        out = asdict(self)
        for key in ("closest_failure", "closest_failure_normalized"):
            value = getattr(self, key)
            out[key] = None if value is None else [float(v) for v in value]
        return out
