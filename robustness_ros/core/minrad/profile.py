"""The failing-fraction profile p(r): how much of each tested sphere fails, with an interval.

Only iid uniform samples of a sphere count (what the confidence statements assume): a
strategy's targeted points (refinement rays, probes, cap centres) say where failures are,
not how common they are. A sphere sampled until its first failure (stop-at-first-failure)
has the exact geometric interval; one sampled to the end the two-sided Clopper-Pearson
interval of its failures. A basin-stability-style robustness profile, from trials minRad
ran anyway.
"""

from __future__ import annotations

from dataclasses import dataclass

from .confidence import clopper_pearson_interval, clopper_pearson_upper, geometric_interval


@dataclass
class SphereSample:
    """The iid uniform samples of one sphere ``|u| = radius``: how many, how many failed, and
    whether sampling stopped at the first failure (``sequential``)."""

    radius: float
    phase: str
    samples: int
    failures: int
    sequential: bool


@dataclass
class ProfileRow:
    """A sphere's failing fraction ``failures / samples`` with its two-sided interval
    ``[p_low, p_high]`` at the run's confidence."""

    radius: float
    phase: str
    samples: int
    failures: int
    p_low: float
    p_high: float

    @property
    def fraction(self) -> float:
        return self.failures / self.samples if self.samples else 0.0


def profile_of(spheres: list[SphereSample], confidence: float) -> list[ProfileRow]:
    """One row per sampled sphere, in the order they were tested."""
    rows = []
    for s in spheres:
        if s.samples <= 0:
            continue
        if s.sequential and s.failures == 1:
            low, high = geometric_interval(s.samples, confidence)
        else:
            low, high = clopper_pearson_interval(s.failures, s.samples, confidence)
        rows.append(ProfileRow(float(s.radius), s.phase, int(s.samples), int(s.failures), low, high))
    return rows


def lower_end(spheres: list[SphereSample], below: float | None, confidence: float) -> tuple[float, int, float | None]:
    """The statistical lower end: the largest sphere below ``below`` (None: any) whose uniform
    samples all recovered (ties: the most samples). Returns ``(radius, samples, bound)`` with
    ``bound`` the one-sided Clopper-Pearson bound on its failing fraction (``0.0, 0, None``
    when there is none)."""
    passed = [s for s in spheres if s.failures == 0 and s.samples > 0 and (below is None or s.radius < below)]
    if not passed:
        return 0.0, 0, None
    top = max(passed, key=lambda s: (s.radius, s.samples))
    return float(top.radius), int(top.samples), clopper_pearson_upper(0, int(top.samples), confidence)
