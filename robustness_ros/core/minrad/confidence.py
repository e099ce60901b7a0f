"""How sure a sampled statement is: the Clopper-Pearson bound on a failing fraction.

If ``n`` independent uniform samples of a sphere show ``k`` failures, the sphere's failing
fraction is below ``clopper_pearson_upper(k, n, confidence)`` with that (one-sided)
confidence; for ``k = 0`` this is ``1 - (1 - confidence)^(1/n)``, about ``3/n`` at 95 % (the
rule of three). The general case solves ``P(Binomial(n, p) <= k) = 1 - confidence`` for
``p`` by bisection, with the binomial CDF summed exactly in log space (equivalent to the
beta quantile ``I^-1_{confidence}(k + 1, n - k)``; scipy is not needed).
"""

from __future__ import annotations

import math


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
