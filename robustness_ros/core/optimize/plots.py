"""Plots of design optimisation (matplotlib Agg, no display): convergence, the grid
landscape R*(p) for 1-/2-D P, the CMA-ES path over it, and the n_s variance study that
sizes the minRad runs an optimisation makes.

All take the result objects of :mod:`.result` / :mod:`.variance` (or their dicts from
``result.json``) and return the path written.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> Path:
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _get(obj, key):
    return obj[key] if isinstance(obj, Mapping) else getattr(obj, key)


def plot_convergence(result, path) -> Path:
    """Best-so-far and per-generation best/mean radius against evaluations."""
    plt = _pyplot()
    history = _get(result, "history")
    evals = [_get(h, "evaluations") for h in history]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.step(evals, [_get(h, "best_radius") for h in history], where="post", c="k", lw=1.8, label="best so far")
    ax.plot(evals, [_get(h, "generation_best_radius") for h in history], "o-", c="tab:blue", ms=4,
            label="generation best")
    ax.plot(evals, [_get(h, "generation_mean_radius") for h in history], "s--", c="tab:gray", ms=3,
            label="generation mean")
    ax.set_xlabel("robustness evaluations")
    ax.set_ylabel("R* (normalised)")
    ax.set_title(f"{_get(result, 'experiment')}: {_get(result, 'method')} convergence")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def _axis_label(landscape, i: int) -> str:
    return landscape["names"][i]


def plot_landscape(landscape: Mapping, path, result=None) -> Path:
    """R*(p) over a 1-D grid (a curve with its bracket) or a 2-D grid (a colour map), with
    the best node marked."""
    plt = _pyplot()
    axes = [np.asarray(a) for a in landscape["axes"]]
    shape = tuple(len(a) for a in axes)
    radius = np.array([np.nan if r is None else r for r in landscape["radius"]], dtype=float).reshape(shape)
    upper = np.array([np.nan if r is None else r for r in landscape["radius_upper"]], dtype=float).reshape(shape)
    free = [i for i, n in enumerate(shape) if n > 1]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    best = _get(result, "best") if result is not None else None
    if len(free) <= 1:
        i = free[0] if free else 0
        r, u = radius.reshape(-1), upper.reshape(-1)
        ax.fill_between(axes[i], r, u, color="tab:blue", alpha=0.25, step=None, label="R* bracket")
        ax.plot(axes[i], r, "o-", c="tab:blue", label="R* (lower)")
        if best is not None:
            ax.plot([_get(best, "parameters")[landscape["names"][i]]], [_get(best, "radius")], "*", ms=14,
                    c="tab:orange", label="best")
        ax.set_xlabel(_axis_label(landscape, i))
        ax.set_ylabel("R* (normalised)")
        ax.legend(fontsize=8)
    else:
        i, j = free[:2]
        z = radius.reshape(shape[i], shape[j]) if len(shape) == 2 else radius.squeeze()
        mesh = ax.pcolormesh(axes[i], axes[j], z.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="R* (normalised)")
        if best is not None:
            best_p = _get(best, "parameters")
            ax.plot([best_p[landscape["names"][i]]], [best_p[landscape["names"][j]]], "*",
                    ms=16, c="tab:orange", mec="k", label="best")
            ax.legend(fontsize=8)
        ax.set_xlabel(_axis_label(landscape, i))
        ax.set_ylabel(_axis_label(landscape, j))
    ax.set_title("robustness landscape R*(p)")
    return _save(fig, path)


def plot_path(result, path, landscape: Mapping | None = None) -> Path:
    """The CMA-ES run in a 2-D P: every candidate (coloured by generation), the
    distribution mean per generation joined in order, the best candidate; over the grid
    landscape when one is given."""
    plt = _pyplot()
    names = _get(result, "parameter_names")
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    if landscape is not None:
        axes = [np.asarray(a) for a in landscape["axes"]]
        z = np.array([np.nan if r is None else r for r in landscape["radius"]], dtype=float).reshape(
            len(axes[0]), len(axes[1]))
        mesh = ax.pcolormesh(axes[0], axes[1], z.T, shading="nearest", cmap="viridis", alpha=0.85)
        fig.colorbar(mesh, ax=ax, label="grid R* (normalised)")
    cands = _get(result, "candidates")
    p = np.array([[_get(c, "parameters")[n] for n in names] for c in cands])
    gens = np.array([_get(c, "generation") for c in cands])
    sc = ax.scatter(p[:, 0], p[:, 1], c=gens, cmap="autumn", s=18, edgecolors="k", linewidths=0.3, zorder=3)
    fig.colorbar(sc, ax=ax, label="generation")
    means = [h for h in (_get(g, "mean_parameters") for g in _get(result, "history")) if h is not None]
    mean = _get(result, "mean")
    if mean is not None:
        means.append(_get(mean, "parameters"))
    if means:
        m = np.array([[q[n] for n in names] for q in means])
        ax.plot(m[:, 0], m[:, 1], "o-", c="white", mec="k", ms=5, lw=1.5, zorder=4, label="CMA-ES mean")
    best = _get(result, "best")
    if best is not None:
        best_p = _get(best, "parameters")
        ax.plot([best_p[names[0]]], [best_p[names[1]]], "*", ms=16, c="tab:cyan", mec="k",
                zorder=5, label=f"best R* = {_get(best, 'radius'):.3g}")
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_title(f"{_get(result, 'experiment')}: CMA-ES path")
    ax.legend(fontsize=8, loc="upper right")
    return _save(fig, path)


def plot_variance(study, path) -> Path:
    """R* over repeated seeds against samples per radius n_s: box plots with the range,
    and the mean simulations per run on a second axis."""
    plt = _pyplot()
    rows = _get(study, "rows")
    ns = [_get(r, "samples") for r in rows]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.boxplot([_get(r, "radii") for r in rows], positions=range(len(ns)), widths=0.5, whis=(0, 100))
    ax.set_xticks(range(len(ns)), [str(n) for n in ns])
    ax.set_xlabel("samples per radius n_s")
    ax.set_ylabel("R* (normalised)")
    ax2 = ax.twinx()
    ax2.plot(range(len(ns)), [_get(r, "mean_simulations") for r in rows], "s--", c="tab:red", ms=4)
    ax2.set_ylabel("simulations per run (mean)", color="tab:red")
    ax.set_title(f"{_get(study, 'experiment')}: spread of R* over {_get(study, 'repeats')} seeds")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_validation(result, path) -> Path:
    """Per re-measured design: its in-run bracket beside the held-out lower and upper ends over
    the seeds (mean with min-max bars), so an optimistic in-run score shows."""
    plt = _pyplot()
    designs = result.validation.designs
    k = np.arange(len(designs))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for offset, spread, colour, label in ((-0.12, "lower", "tab:blue", "held-out lower end"),
                                          (0.12, "upper", "tab:red", "held-out upper end")):
        s = [getattr(d, spread) for d in designs]
        mean = np.array([v.mean for v in s])
        ax.errorbar(k + offset, mean, yerr=[mean - [v.min for v in s], np.array([v.max for v in s]) - mean],
                    fmt="o", c=colour, capsize=4, label=label)
    in_run = [(i, d) for i, d in enumerate(designs) if d.in_run is not None]
    ax.vlines([i for i, _ in in_run], [d.in_run for _, d in in_run], [d.in_run_upper for _, d in in_run],
              colors="k", lw=5, alpha=0.35, label="in-run bracket")
    ax.set_xticks(k, [d.label for d in designs])
    ax.set_ylabel("R* (normalised)")
    v = result.validation
    ax.set_title(f"{result.experiment}: held-out R* ({len(v.seeds)} seeds x {v.samples} samples)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)
