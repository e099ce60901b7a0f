"""Plots for verification, drawn with matplotlib's Agg backend (no display needed).

``plot_grid`` draws the brute-force recover/fail map in physical units with the minRad
bracket over it: the circle ``|u| = R`` in normalised D is an ellipse (piecewise, for
asymmetric bounds) in physical units. ``plot_bisection_history`` draws the radius tested
in each bisection iteration and whether it held, with the final bracket.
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
        ax.plot(lo[:, 0], lo[:, 1], "k-", lw=1.6, label=f"minRad R = {result.radius:.4g}")
        if result.radius_upper > result.radius:
            hi = radius_curve(grid.space, result.radius_upper)
            ax.plot(hi[:, 0], hi[:, 1], "k--", lw=1.0, label=f"upper {result.radius_upper:.4g}")
        if result.closest_failure is not None:
            cf = result.closest_failure
            ax.plot([cf[0]], [cf[1]], "*", ms=12, c="tab:orange", label="closest failure")
    d0, d1 = grid.space.dimensions
    ax.set_xlabel(f"{d0.name} [{d0.unit}]" if d0.unit else d0.name)
    ax.set_ylabel(f"{d1.name} [{d1.unit}]" if d1.unit else d1.name)
    ax.set_title(title or "recover/fail map")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_bisection_history(radii, recovered, radius_lower: float, radius_upper: float, path: str | Path,
                           title: str = "") -> Path:
    """Save the bisection history: radius per iteration (green = every sample recovered,
    red = a sample failed) converging on the shaded bracket ``[radius_lower, radius_upper]``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    its = np.arange(1, len(radii) + 1)
    ax.axhspan(radius_lower, radius_upper, color="0.85", label=f"R* in [{radius_lower:.4g}, {radius_upper:.4g}]")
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
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
