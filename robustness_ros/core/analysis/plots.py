"""Plots for verification, drawn with matplotlib's Agg backend (no display needed).

``plot_grid`` draws the brute-force recover/fail map in physical units with minRad's two
ends over it: the circle ``|u| = R`` in normalised D is an ellipse (piecewise, for
asymmetric bounds) in physical units. ``plot_profile`` draws p(r), the failing fraction of
every uniformly sampled sphere with its interval, and the two ends.
``plot_bisection_history`` draws the radius tested in each bisection iteration and whether
it held.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .brute_force import GridMap


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: str | Path) -> Path:
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def radius_curve(space, radius: float, n: int = 361) -> np.ndarray:
    """Physical points of the normalised circle ``|u| = radius`` (2-D spaces), shape (n, 2)."""
    t = np.linspace(0.0, 2 * np.pi, n)
    return space.to_physical(radius * np.column_stack([np.cos(t), np.sin(t)]))


def plot_grid(grid: GridMap, path: str | Path, result=None, title: str = "") -> Path:
    """Save the recover/fail map (and ``result``'s minRad bracket, if given) as an image."""
    plt = _pyplot()
    s0, s1 = grid.physical_axes
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    failed = ~grid.recovered
    x, y = np.meshgrid(s0, s1, indexing="ij")
    ax.scatter(x[~failed], y[~failed], s=12, c="tab:green", marker="o", label="recovers")
    ax.scatter(x[failed], y[failed], s=12, c="tab:red", marker="x", label="fails")
    if result is not None:
        lo = radius_curve(grid.space, result.radius)
        ax.plot(lo[:, 0], lo[:, 1], "k--", lw=1.0, label=f"R_lo = {result.radius:.4g} (statistical)")
        if result.closest_failure is not None:
            hi = radius_curve(grid.space, result.radius_upper)
            ax.plot(hi[:, 0], hi[:, 1], "k-", lw=1.6, label=f"R_hi = {result.radius_upper:.4g} (certified)")
            cf = result.closest_failure
            ax.plot([cf[0]], [cf[1]], "*", ms=12, c="tab:orange", label="critical disturbance")
    d0, d1 = grid.space.dimensions
    ax.set_xlabel(f"{d0.name} [{d0.unit}]" if d0.unit else d0.name)
    ax.set_ylabel(f"{d1.name} [{d1.unit}]" if d1.unit else d1.name)
    ax.set_title(title or "recover/fail map")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    return _save(plt, fig, path)


def plot_bisection_history(radii, recovered, radius_lower: float, radius_upper: float, path: str | Path,
                           title: str = "") -> Path:
    """Save the bisection history: radius per iteration (green = every sample recovered,
    red = a sample failed) converging on the shaded bracket ``[radius_lower, radius_upper]``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    its = np.arange(1, len(radii) + 1)
    ax.axhspan(radius_lower, radius_upper, color="0.85",
               label=f"R_lo {radius_lower:.4g} (statistical), R_hi {radius_upper:.4g} (certified)")
    ax.plot(its, radii, "-", c="0.5", lw=1.0)
    ok = np.asarray(recovered, dtype=bool)
    ax.scatter(its[ok], np.asarray(radii)[ok], c="tab:green", marker="o", zorder=3, label="all samples recovered")
    ax.scatter(its[~ok], np.asarray(radii)[~ok], c="tab:red", marker="x", zorder=3, label="a sample failed")
    ax.set_xlabel("iteration")
    ax.set_ylabel("radius (normalised)")
    ax.set_xticks(its)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.set_title(title or "minRad bisection")
    ax.legend(fontsize=8, loc="upper right")
    return _save(plt, fig, path)


def plot_profile(radius, samples, failures, low, high, radius_lower: float, radius_upper: float | None,
                 path: str | Path, title: str = "") -> Path:
    """Save p(r): per uniformly sampled sphere its failing fraction ``failures / samples``
    with the interval ``[low, high]``, the statistical lower end and (when certified) the
    upper end as vertical lines."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    r = np.asarray(radius, dtype=float)
    n = np.maximum(np.asarray(samples, dtype=float), 1)
    p = np.asarray(failures, dtype=float) / n
    lo, hi = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    ax.errorbar(r, p, yerr=[p - lo, hi - p], fmt="o", ms=4, c="tab:blue", ecolor="0.6", capsize=2,
                label="failing fraction of a sphere (95 % interval)")
    for x, y, k, m in zip(r, p, failures, samples, strict=True):
        ax.annotate(f"{k}/{m}", (x, y), textcoords="offset points", xytext=(3, 4), fontsize=6, color="0.3")
    ax.axvline(radius_lower, c="tab:green", ls="--", lw=1.2, label=f"R_lo = {radius_lower:.4g} (statistical)")
    if radius_upper is not None:
        ax.axvline(radius_upper, c="tab:red", ls="-", lw=1.2, label=f"R_hi = {radius_upper:.4g} (certified)")
    ax.set_xlabel("radius |u| (normalised)")
    ax.set_ylabel("failing fraction p(r)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    ax.set_title(title or "failing-fraction profile p(r)")
    ax.legend(fontsize=7, loc="upper left")
    return _save(plt, fig, path)
