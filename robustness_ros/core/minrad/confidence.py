"""How sure a sampled statement is: Clopper-Pearson bounds, and what each tested sphere says.

If ``n`` independent uniform samples of a sphere show ``k`` failures, the sphere's failing
fraction is below ``clopper_pearson_upper(k, n, confidence)`` with that (one-sided)
confidence; for ``k = 0`` this is ``1 - (1 - confidence)^(1/n)``, about ``3/n`` at 95 % (the
rule of three). The general case solves ``P(Binomial(n, p) <= k) = 1 - confidence`` for
``p`` by bisection, with the binomial CDF summed exactly in log space (equivalent to the
beta quantile ``I^-1_{confidence}(k + 1, n - k)``; scipy is not needed).

The failing-fraction profile p(r) applies them to every sphere a run sampled uniformly
(:class:`SphereSample`, :func:`profile_of`), and :func:`lower_end` picks the run's lower end.
Only iid uniform samples of a sphere count (what the confidence statements assume): a
strategy's targeted points (refinement rays, probes, cap centres) say where failures are, not
how common they are. A sphere sampled until its first failure (stop-at-first-failure) has the
exact geometric interval; one sampled to the end the two-sided Clopper-Pearson interval of its
failures. A basin-stability-style robustness profile, from trials minRad ran anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def _check(k: int, n: int, confidence: float) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n (number of samples) must be an integer >= 1, got {n!r}")
    if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= n:
        raise ValueError(f"k (failures) must be an integer in [0, n={n}], got {k!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")


def binomial_cdf(k: int, n: int, p: float) -> float:
    """``P(X <= k)`` for ``X ~ Binomial(n, p)``, summed exactly in log space."""
    if p <= 0:
        return 1.0
    if p >= 1:
        return 1.0 if k >= n else 0.0
    lp, lq = math.log(p), math.log1p(-p)
    logs = [math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * lp + (n - i) * lq
            for i in range(k + 1)]
    top = max(logs)
    return min(1.0, math.exp(top) * math.fsum(math.exp(v - top) for v in logs))


def clopper_pearson_upper(k: int, n: int, confidence: float = 0.95) -> float:
    """One-sided upper confidence bound of a binomial proportion (``k`` of ``n``)."""
    _check(k, n, confidence)
    if k == n:
        return 1.0
    alpha = 1.0 - confidence
    if k == 0:
        return 1.0 - alpha ** (1.0 / n)
    lo, hi = k / n, 1.0  # cdf(k; p) decreases in p from > alpha at p = k/n to 0 at p = 1
    for _ in range(200):
        mid = (lo + hi) / 2
        if binomial_cdf(k, n, mid) > alpha:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return (lo + hi) / 2


def clopper_pearson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided Clopper-Pearson interval (each tail ``(1 - confidence) / 2``)."""
    _check(k, n, confidence)
    tail = (1.0 - confidence) / 2
    upper = clopper_pearson_upper(k, n, 1.0 - tail)
    lower = 0.0 if k == 0 else 1.0 - clopper_pearson_upper(n - k, n, 1.0 - tail)
    return lower, upper


def geometric_interval(m: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact two-sided interval of a failing fraction ``p`` when uniform samples were drawn
    until the first failure and it came at sample ``m`` (``P(N <= m) = 1 - (1 - p)^m``)."""
    if isinstance(m, bool) or not isinstance(m, int) or m < 1:
        raise ValueError(f"m (the sample that failed first) must be an integer >= 1, got {m!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    tail = (1.0 - confidence) / 2
    low = 1.0 - (1.0 - tail) ** (1.0 / m)
    high = 1.0 if m == 1 else 1.0 - tail ** (1.0 / (m - 1))
    return low, high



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
