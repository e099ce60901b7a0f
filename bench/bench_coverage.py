"""Coverage calibration of every minRad strategy on systems with a known R*.

Does a strategy's result bracket the true R*, is its statistical claim calibrated, and at
what cost? For each case family of ``coverage_systems.py``, ``--seeds`` random instances
(instance ``k`` is run with estimator seed ``k``) go through the public API,
``estimate_min_radius(batch=..., space=..., strategy=..., samples=n_s, iterations=8)``,
with ``max_radius = 1``. Per cell:

- ``lo ok``: fraction of seeds with ``R_lo <= R* + 0.005`` (``radius``: the statistical end holds);
- ``hi ok``: fraction with ``R_hi - R* <= 0.01`` (``radius_upper``; a run that simulated no
  failure is not ok: its upper end is not certified);
- ``both``: both at once;
- ``p ok``: calibration of the lower end's claim: fraction of seeds where the true failing
  fraction of the sphere ``|u| = R_lo`` (Monte Carlo, 20,000 points) is below the reported
  ``failure_fraction_bound`` (a run without a bound claims nothing and counts as ok); at 95 %
  confidence this should be >= 95 %;
- ``ball ok``: the same for the ball statement (critical): the true failing fraction of the ball
  ``|u| < ball_radius`` under the distribution sampled (radius and direction uniform; Monte
  Carlo, 20,000 points) is below ``ball_failure_fraction_bound``;
- ``stmt``: both statements true and no "R* >= max_radius" claimed (the lower end's statement);
  ``hi+stmt``: that and ``hi ok`` at once, the criterion for failing sets inside the ball;
- ``med dR``: the median of ``R_hi - R*`` over the certified runs;
- mean and max counted simulations.

Strategies: ``critical``, ``bisection`` and ``adaptive`` at the default ``n_s = 16``, and
``bisection@eq`` / ``adaptive@eq``: the same strategy at an *equal budget*, the largest ``n_s``
of 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64 whose mean cost on the first 20 instances stays within
critical's mean on that case. Every certified result is checked: the reported
``closest_failure_normalized`` (and ``closest_failure``, physical) really fails and its norm,
``radius_upper`` for ``critical``, is >= R*.

    python bench/bench_coverage.py            # every case, 100 seeds, single process (a few minutes)
    python bench/bench_coverage.py --quick    # the 5 acceptance cases, 30 seeds (< 30 s)
    python bench/bench_coverage.py --cases "halfspace d=6" --strategies critical adaptive@eq
"""

from __future__ import annotations

import argparse
import sys
import time

import coverage_systems as S  # the sibling module: python puts the script's directory on sys.path
import numpy as np

from robustness_ros import estimate_min_radius

LO_TOL, HI_TOL = 0.005, 0.01
SAMPLES, ITERATIONS = 16, 8
LADDER = (2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64)
EQ_INSTANCES = 20  # instances the equal-budget n_s is chosen on
MC_POINTS = 20_000
STRATEGIES = ("critical", "bisection", "bisection@eq", "adaptive", "adaptive@eq")


CRITICAL_SETTINGS: dict = {}  # --verify-samples / --refine-budget: critical's own settings


def run(case: S.Case, strategy: str, seed: int, samples: int = SAMPLES):
    """One minRad run on ``case`` through the public API."""
    extra = CRITICAL_SETTINGS if strategy == "critical" else {}
    return estimate_min_radius(batch=case.system, space=case.space, strategy=strategy, samples=samples,
                               iterations=ITERATIONS, seed=seed, **extra)


def check_certificate(case: S.Case, res) -> None:
    """The upper end is a simulated failure: it must fail again, at a norm >= R*."""
    if not res.certified:
        return
    u = np.asarray(res.closest_failure_normalized, dtype=float)
    assert not case.recovers(u[None, :])[0], f"{case.name}: the reported closest failure recovers"
    assert not case.system(np.asarray(res.closest_failure, dtype=float)[None, :])[0], \
        f"{case.name}: the physical closest failure recovers"
    assert res.closest_failure_norm >= case.r_star - 1e-12, f"{case.name}: a failure closer than R*"
    assert abs(np.linalg.norm(u) - res.closest_failure_norm) < 1e-12
    if res.strategy == "critical":
        assert res.closest_failure_norm == res.radius_upper


def true_failing_fraction(case: S.Case, radius: float, seed: int, n: int = MC_POINTS) -> float:
    """Monte Carlo failing fraction of the sphere ``|u| = radius`` (normalised; fixed draws per seed)."""
    g = np.random.default_rng([31337, seed]).standard_normal((n, case.space.dim))
    return float(np.mean(~case.recovers(radius * g / np.linalg.norm(g, axis=1, keepdims=True))))


def true_ball_fraction(case: S.Case, radius: float, seed: int, n: int = MC_POINTS) -> float:
    """Monte Carlo failing fraction of the ball ``|u| < radius`` with radius and direction uniform."""
    rng = np.random.default_rng([27183, seed])
    g = rng.standard_normal((n, case.space.dim))
    r = radius * rng.random(n)
    return float(np.mean(~case.recovers(r[:, None] * g / np.linalg.norm(g, axis=1, keepdims=True))))


def score(cases: list[S.Case], results: list) -> dict:
    """The cell's fractions and costs (see the module docstring)."""
    lo, hi, calib, ball, claims, gaps = [], [], [], [], [], []
    for k, (case, res) in enumerate(zip(cases, results, strict=True)):
        check_certificate(case, res)
        lo.append(res.radius <= case.r_star + LO_TOL)
        hi.append(res.certified and res.radius_upper - case.r_star <= HI_TOL)
        if res.certified:
            gaps.append(res.radius_upper - case.r_star)
        bound = res.failure_fraction_bound
        calib.append(bound is None or true_failing_fraction(case, res.radius, k) <= bound)
        b = getattr(res, "ball_failure_fraction_bound", None)
        ball.append(b is None or true_ball_fraction(case, res.ball_radius, k) <= b)
        claims.append(not any("R* >=" in w for w in res.warnings))
    lo, hi, stmt = np.array(lo), np.array(hi), np.array(calib) & np.array(ball) & np.array(claims)
    sims = np.array([r.simulations for r in results])
    return {"lo": lo.mean(), "hi": hi.mean(), "both": (lo & hi).mean(), "p": np.mean(calib), "ball": np.mean(ball),
            "stmt": stmt.mean(), "hi_stmt": (hi & stmt).mean(),
            "gap": float(np.median(gaps)) if gaps else None, "mean": sims.mean(), "max": int(sims.max())}


def equal_budget_samples(strategy: str, cases: list[S.Case], target_mean: float) -> int:
    """The largest n_s of :data:`LADDER` whose mean simulations on the first instances stay
    within ``target_mean`` (the ladder stops at the first n_s above it)."""
    best = LADDER[0]
    for ns in LADDER[1:]:
        sims = [run(case, strategy, k, ns).simulations for k, case in enumerate(cases[:EQ_INSTANCES])]
        if np.mean(sims) > target_mean:
            break
        best = ns
    return best


def cell(cases: list[S.Case], strategy: str, critical_mean: float | None) -> tuple[str, dict, list]:
    """Run one strategy on every instance; returns its label, score and results."""
    base, _, eq = strategy.partition("@")
    samples = SAMPLES
    if eq:
        if critical_mean is None:
            raise SystemExit(f"{strategy} needs critical in --strategies before it (its budget is critical's)")
        samples = equal_budget_samples(base, cases, critical_mean)
    results = [run(case, base, k, samples) for k, case in enumerate(cases)]
    return (f"{strategy} (n_s={samples})" if eq else strategy), score(cases, results), results


def row(case: str, label: str, sc: dict) -> str:
    gap = "-" if sc["gap"] is None else f"{sc['gap']:.4f}"
    return (f"| {case} | {label} | {sc['lo']:.0%} | {sc['hi']:.0%} | {sc['both']:.0%} | {sc['p']:.0%} | "
            f"{sc['ball']:.0%} | {sc['stmt']:.0%} | {sc['hi_stmt']:.0%} | {gap} | {sc['mean']:.0f} | {sc['max']} |")


PHASES = ("origin", "search", "ray", "normal", "step", "es", "verify", "interior")


def anatomy_row(case: str, results: list) -> str:
    """Where critical's simulations go (mean per phase), how often more than one verification
    sphere was needed and how often the tangent-plane steps stalled (the ES ran)."""
    mean = [np.mean([r.phase_simulations.get(p, 0) for r in results]) for p in PHASES]
    spheres = np.mean([sum(row.phase == "verify" for row in r.profile) > 1 for r in results])
    stalled = np.mean([r.phase_simulations.get("es", 0) > 0 for r in results])
    batches = np.mean([len(r.history) for r in results])
    cells = " | ".join(f"{m:.0f}" for m in mean)
    return (f"| {case} | {cells} | {np.mean([r.simulations for r in results]):.0f} | {batches:.0f} | "
            f"{spheres:.0%} | {stalled:.0%} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=None, help="instances per case (default 100, --quick 30)")
    ap.add_argument("--quick", action="store_true", help="the acceptance cases only, 30 seeds")
    ap.add_argument("--cases", nargs="+", default=None, help=f"case families (default all): {list(S.CASES)}")
    ap.add_argument("--strategies", nargs="+", default=None, choices=STRATEGIES, metavar="STRATEGY",
                    help=f"default: all of {list(STRATEGIES)}")
    ap.add_argument("--phases", action="store_true", help="also a table of critical's simulations per phase")
    ap.add_argument("--verify-samples", type=int, default=None, help="critical's verify_samples (default 4 n_s)")
    ap.add_argument("--refine-budget", type=int, default=None, help="critical's refine_budget (default n_s n_i)")
    args = ap.parse_args(argv)
    CRITICAL_SETTINGS.clear()
    CRITICAL_SETTINGS.update({k: v for k, v in (("verify_samples", args.verify_samples),
                                                ("refine_budget", args.refine_budget)) if v is not None})
    seeds = args.seeds or (30 if args.quick else 100)
    cases = args.cases or (list(S.ACCEPTANCE) if args.quick else list(S.CASES))
    unknown = [c for c in cases if c not in S.CASES]
    if unknown:
        ap.error(f"unknown case(s) {unknown}; known: {list(S.CASES)}")
    strategies = args.strategies or list(STRATEGIES)
    t0 = time.perf_counter()
    print(f"{seeds} seeds per cell, n_s = {SAMPLES}, n_i = {ITERATIONS}, max_radius = 1, "
          f"critical {CRITICAL_SETTINGS or 'defaults'}; lo ok: R_lo <= R* + {LO_TOL}; hi ok: R_hi - R* <= {HI_TOL}\n")
    print("| case | strategy | lo ok | hi ok | both | p ok | ball ok | stmt | hi+stmt | med dR | mean sims | max sims |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    acceptance, interior, unhittable, anatomy = [], [], [], []
    for name in cases:
        instances = [S.make_case(name, k) for k in range(seeds)]
        critical_mean = None
        for strategy in strategies:
            t = time.perf_counter()
            label, sc, results = cell(instances, strategy, critical_mean)
            if strategy == "critical":
                critical_mean = sc["mean"]
                anatomy.append(anatomy_row(name, results))
                if name in S.ACCEPTANCE:
                    acceptance.append(sc)
                if name in S.INTERIOR:
                    interior.append(sc)
                if name in S.UNHITTABLE:
                    unhittable.append(sc)
            print(row(name, label, sc), flush=True)
            print(f"  {name} / {label}: {time.perf_counter() - t:.1f} s", file=sys.stderr)
    if args.phases and anatomy:
        print(f"\ncritical, mean simulations per phase:\n\n| case | {' | '.join(PHASES)} | total | batches | "
              "> 1 verify sphere | ES ran |")
        print("|---" * (len(PHASES) + 5) + "|")
        print("\n".join(anatomy))
    status = 0
    if acceptance:
        ok = all(sc["lo"] >= 0.9 and sc["hi"] >= 0.9 and sc["mean"] <= 2 * SAMPLES * ITERATIONS for sc in acceptance)
        print(f"\nacceptance (critical: lo ok and hi ok >= 90 %, mean sims <= {2 * SAMPLES * ITERATIONS}, "
              f"on {len(acceptance)} acceptance cases): {'PASS' if ok else 'FAIL'}")
        status = 0 if ok else 1
    if interior:
        ok = all(sc["hi_stmt"] >= 0.9 for sc in interior)
        print(f"interior (critical: hi ok and the statement true >= 90 % on {len(interior)} cases whose failing set "
              f"reaches no outer sphere): {'PASS' if ok else 'FAIL'}")
        status |= 0 if ok else 1
    if unhittable:
        ok = all(sc["stmt"] == 1.0 for sc in unhittable)
        print(f"too small to hit (critical: the statement true in every seed on {len(unhittable)} cases): "
              f"{'PASS' if ok else 'FAIL'}")
        status |= 0 if ok else 1
    print(f"total {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
