"""The default (critical) estimate on failure geometries outside bench_coverage's families.

Each case has R* in closed form: a narrow failing cone, an 8-D half-space, physical bounds
that are far from symmetric, two half-spaces 0.02 apart in 5-D, a rotated thin 6-D
ellipsoid. For every seed it checks the certificate (the reported closest failure fails and
lies at |u| = R_hi >= R*) and prints, per case, the spread of R_hi - R*, how often the lower
end is at or below R* and the mean counted simulations, at the default settings.

    python bench/bench_geometries.py [--seeds 40]
"""

from __future__ import annotations

import argparse

import numpy as np

from robustness_ros import Dimension, DisturbanceSpace, estimate_min_radius


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def cube(d: int) -> DisturbanceSpace:
    return DisturbanceSpace([Dimension(f"u{i}", -1.0, 1.0) for i in range(d)])


def cases():
    """``(name, space, batch(physical (n, d)) -> recovered, R*)``."""
    axis = unit([1, 2, -1])

    def cone(s):  # fails beyond 0.35 inside a 25 degree cone: a thin cap at every radius
        norm = np.linalg.norm(s, axis=1)
        return ~((norm >= 0.35) & (s @ axis > np.cos(np.radians(25)) * norm))

    yield "cone d=3 (25 deg)", cube(3), cone, 0.35
    w = unit(np.random.default_rng(3).standard_normal(8))
    yield "half-space d=8", cube(8), lambda s: s @ w < 0.5, 0.5
    # push in [-200, 50] N: fails at push <= -120 N (u = -0.6) or >= 40 N (u = 0.8)
    asym = DisturbanceSpace([Dimension("push", -200.0, 50.0, "N"), Dimension("angle", -3.0, 3.0, "rad")])
    yield "asymmetric bounds d=2", asym, lambda s: (s[:, 0] > -120.0) & (s[:, 0] < 40.0), 0.6
    a, b = unit([1, 1, 0, 0, 1]), unit([-1, 0, 1, 1, 0])
    yield "two basins 0.42/0.44 d=5", cube(5), lambda s: (s @ a < 0.42) & (s @ b < 0.44), 0.42
    q, _ = np.linalg.qr(np.random.default_rng(5).standard_normal((6, 6)))
    axes = np.array([0.3, 2.0, 2.5, 1.8, 2.2, 3.0])
    yield "thin ellipsoid rotated d=6", cube(6), lambda s: np.sum(((s @ q) / axes) ** 2, axis=1) <= 1.0, 0.3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=40)
    args = ap.parse_args(argv)
    print(f"| case | R* | R_hi - R* median | max | R_lo <= R* | mean simulations |  ({args.seeds} seeds)")
    print("|---|---|---|---|---|---|")
    for name, space, batch, r_star in cases():
        hi, lo_ok, sims = [], 0, []
        for seed in range(args.seeds):
            r = estimate_min_radius(batch=batch, space=space, seed=seed)
            assert r.closest_failure is not None, f"{name} seed {seed}: no failure found"
            assert not batch(np.asarray(r.closest_failure, dtype=float)[None, :])[0], f"{name}: certificate recovers"
            assert r.radius_upper >= r_star - 1e-12, f"{name} seed {seed}: a failure closer than R*"
            hi.append(r.radius_upper - r_star)
            lo_ok += r.radius <= r_star + 1e-12
            sims.append(r.simulations)
        print(f"| {name} | {r_star:g} | {np.median(hi):.4f} | {np.max(hi):.4f} | {lo_ok}/{args.seeds} "
              f"| {np.mean(sims):.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
