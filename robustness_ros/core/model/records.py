"""The records of a minRad run: one per decided trial, one per iteration.

They are what a run reports as it goes: the MCAP log writes them, ROS feedback and progress
bars are built from them, and the sinks of a run's context receive them
(``core/minrad/context.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .system import TrialResult

ORIGIN_ITERATION = -1  # TrialRecord.iteration of the trials before the first radius (origin, attractor check)


@dataclass
class TrialRecord:
    """One finished trial, passed to ``on_trial`` (decided, counted) or ``on_extra`` (run
    past its batch's deciding failure: ``counted`` False, in no count or radius): the MCAP
    log and ROS feedback hook in here. ``iteration`` is :data:`ORIGIN_ITERATION` (-1) for the
    zero-disturbance check and the attractor check's trials."""

    trial_id: int
    iteration: int
    radius: float
    normalized: np.ndarray
    disturbance: np.ndarray
    result: TrialResult
    phase: str = ""   # which step of the run simulated it (origin, search, ray, normal, step, es, verify)
    counted: bool = True  # False: it ran past the deciding failure of its batch and decides nothing


@dataclass
class IterationRecord:
    """One bisection iteration (one batch for the critical strategy): the radius tested, what
    it decided, and the ends after it (``radius_lower``: the statistical lower end,
    ``radius_upper``: the closest failure so far, or ``max_radius``)."""

    iteration: int
    radius: float
    all_recovered: bool
    samples_done: int
    samples_total: int
    failures: int
    radius_lower: float
    radius_upper: float
    simulations: int  # counted simulations so far in the run
    probes: int = 0   # extra points simulated around a new failure (adaptive strategy)
    phase: str = ""   # critical strategy: the step this batch belongs to (its iterations are batches)
