"""How a minRad result is said in words: the certified upper end, the statistical lower end.

One phrasing for every place a person reads a result (the CLI, the ROS client and server
logs, the demo), so none of them claims more than the run showed: the upper end is a fact
(a failing disturbance was simulated there), the lower end is a statement about one
sphere's (and a ball's) failing fraction at a confidence, and "R* in [lo, hi]" is never printed.
"""

from __future__ import annotations

from collections.abc import Sequence


def disturbance_text(names: Sequence[str], values: Sequence[float], units: Sequence[str] = ()) -> str:
    """``push_x = 216 N, push_y = -5.91 N``."""
    units = list(units) + [""] * (len(names) - len(units))
    return ", ".join(f"{n} = {v:.4g}{(' ' + u) if u else ''}" for n, v, u in zip(names, values, units, strict=False))


def upper_end(radius_upper: float, certified: bool, names: Sequence[str], closest: Sequence[float],
              direction: Sequence[float] = (), units: Sequence[str] = ()) -> str:
    """The certified statement: ``R* <= 0.7441, certified: angle = 2.2 rad, ... fails (direction ...)``."""
    if not certified:
        return f"no failure found up to |u| = {radius_upper:.6g}: nothing certified (R* may be larger)"
    text = f"R* <= {radius_upper:.6g}, certified: {disturbance_text(names, closest, units)} fails"
    if len(direction):
        text += " (direction " + ", ".join(f"{v:.3g}" for v in direction) + ")"
    return text


def lower_end(radius_lower: float, samples: int, bound: float | None, confidence: float,
              ball_radius: float = 0.0, ball_samples: int = 0, ball_bound: float | None = None) -> str:
    """The statistical statements: the sphere at the lower end, and the ball below it when
    the run sampled one (each about the set that was sampled, nothing beyond it)."""
    if not samples or bound is None:
        text = "no sphere below the upper end had all its uniform samples recover: no lower end"
    else:
        text = (f"no failure in {samples} uniform samples at |u| = {radius_lower:.6g}: the failing fraction of "
                f"that sphere is below {bound:.3g} with {confidence:.0%} confidence")
    if ball_samples and ball_bound is not None:
        text += (f"; no failure in {ball_samples} points of the ball |u| < {ball_radius:.6g} (radius and "
                 f"direction uniform): its failing fraction is below {ball_bound:.3g} with {confidence:.0%} "
                 "confidence")
    return text


def brief(radius_lower: float, radius_upper: float) -> str:
    """Both ends in one phrase, for a line that has no room for the disturbance:
    ``R* <= 0.7188 (certified), no failure sampled at 0.6875``; equal ends mean nothing failed."""
    if radius_lower >= radius_upper:
        return f"no failure found up to |u| = {radius_upper:.5g} (R* may be larger)"
    return f"R* <= {radius_upper:.5g} (certified), no failure sampled at {radius_lower:.5g}"


def result_lines(result, units: Sequence[str] = ()) -> list[str]:
    """Both statements for a :class:`~.result.MinRadResult`."""
    closest = [] if result.closest_failure is None else list(result.closest_failure)
    direction = [] if result.critical_direction is None else list(result.critical_direction)
    return [upper_end(result.radius_upper, result.certified, result.dimension_names, closest, direction, units),
            lower_end(result.radius, result.lower_samples, result.failure_fraction_bound, result.confidence,
                      result.ball_radius, result.ball_samples, result.ball_failure_fraction_bound)]
