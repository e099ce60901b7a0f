"""The ODE systems' compiled trial loop against its limit, and against a peer.

1. For each ODE experiment: trials/s of the package's ``run_batch`` vs a minimal reference
   kernel (``ode_reference.py``: the same equations, dt, horizon and recovery rule as one
   plain numba loop), on the same disturbances (uniform in normalised D, seeded), the best of
   at least ``--repeat`` interleaved rounds (short runs get more, about 1 s each); outcomes and
   deciding steps must be identical. Goal: package time
   within 1.1x of the reference. Also ``run_trial`` one at a time (what minRad's small spheres do).
2. With ``--pybasin``: the pendulum task in pybasin 0.2 (its own venv under build/, Python
   3.12 from pyenv or ``--python312``; created on first use, skipped without the flag), every
   CPU configuration ``pybasin_peer.py`` tries, interleaved with the package's ``run_batch``
   (order alternated, ``--repeat`` rounds, min and median), labels checked identical. Goal:
   the package's ``run_batch`` >= 5x pybasin's fastest at identical labels.
3. With ``--grids``: the brute-force pendulum grids of ``bench_workers.py`` (150 x 150 and the
   160,000-trial 400 x 400), 1 and 2 workers interleaved. Goal: >= 1.7x on the 400 x 400
   grid, never slower on the 150 x 150 one, the same map.

    ./run.sh -- python bench/bench_ode.py [--trials 20000] [--single 300] [--repeat 5] [--systems ...] [--pybasin]
                                          [--grids]

Run it alone on the machine and quote the load average it prints: times drift with load,
the ratios of interleaved runs much less.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import shutil
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np
import ode_reference as ref

from robustness_ros.core.dynamics.recovery import BASE_REASONS
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.model.trial_batch import outcomes
from robustness_ros.core.systems import build_system

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = ["pendulum", "forced_pendulum", "van_der_pol_workspace", "mass_spring", "ellipsoid", "cloth"]
PYBASIN = "pybasin==0.2.0"


def reference_kernel(s, y0: np.ndarray):
    """A call of the system's reference kernel on start states ``y0``."""
    eps, window, t0, dt, n = s.experiment.attractor.eps, s.window_steps, s.start_time, s.dt, s.max_steps
    p, r = s.p, s.ref
    if s.type_name in ("pendulum", "forced_pendulum"):
        return lambda: ref.pendulum(y0, p[0], p[1], p[2], p[3], p[4], t0, dt, n, r, eps, window, p[5])
    if s.type_name == "mass_spring":
        return lambda: ref.mass_spring(y0, p[0], p[1], p[2], p[3], p[4], dt, n, r[0, 0], r[0, 1], eps, window)
    if s.type_name == "van_der_pol":
        return lambda: ref.van_der_pol(y0, p[0], p[1], p[2], dt, n, r, eps, window)
    if s.type_name == "ellipsoid":
        return lambda: ref.ellipsoid(y0, p[1:].copy(), p[0], dt, n, r[0].copy(), eps, window)
    v, f = s.values, s.failure
    constants = (v["node_mass"], v["stiffness"], v["spring_damping"], v["drag"], v["gravity"], v["drive_amplitude"],
                 2 * np.pi / s.experiment.attractor.period, v["drive_vertical"], -1.0 if v["start"] == "up" else 1.0)
    args = (y0, t0, dt, n, r, s.tracked_index, eps, window, s.cols, s.spring_i.astype(np.int64),
            s.spring_j.astype(np.int64), s.rest, s.grid[: s.cols, 0].copy(), constants, f["flip_height"],
            f["max_strain"])
    return lambda: ref.cloth(*args)


def disturbances(s, n: int, seed: int = 0) -> np.ndarray:
    return s.space.to_physical(np.random.default_rng(seed).uniform(-1, 1, (n, s.space.dim)))


def interleaved(fns, repeat: int, seconds: float = 1.0) -> list[float]:
    """Best wall time of each function, run in turn at least ``repeat`` times and until each
    had about ``seconds`` in total (both see the same load; short runs get more rounds)."""
    best = [float("inf")] * len(fns)
    spent = [0.0] * len(fns)
    rounds = 0
    while rounds < repeat or (min(spent) < seconds and rounds < 50):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            fn()
            dt = time.perf_counter() - t
            best[i], spent[i] = min(best[i], dt), spent[i] + dt
        rounds += 1
    return best


def bench_system(name: str, n: int, n_single: int, repeat: int) -> dict:
    t = time.perf_counter()
    s = build_system(load_experiment(name, {"attractor.phases": [0.0]}))  # the reference runs one phase
    d = disturbances(s, n)
    y0 = np.repeat(s.start_state[None, :], n, axis=0)
    s.apply_disturbance(y0, d)
    kernel = reference_kernel(s, np.ascontiguousarray(y0))
    s.run_batch(d[:2])
    codes, steps = kernel()
    first = time.perf_counter() - t
    out = s.run_batch(d)
    names = list(BASE_REASONS) + list(s.reasons)
    same = [(r.reason, round(r.sim_duration / s.dt)) for r in out] == \
        [(names[c], int(k)) for c, k in zip(codes, steps, strict=True)]
    t_pkg, t_ref = interleaved([lambda: s.run_batch(d), kernel], repeat)
    (t_single,) = interleaved([lambda: [s.run_trial(x) for x in d[:n_single]]], repeat)
    total = int(steps.sum())
    return {"trials": n, "same": same, "steps_per_trial": total / n, "recovered": sum(r.recovered for r in out),
            "package": n / t_pkg, "reference": n / t_ref, "ratio": t_pkg / t_ref, "single": n_single / t_single,
            "ns_per_step": t_pkg / total * 1e9, "build_and_first_calls_s": first, "dt": s.dt}


def python312(given: str | None) -> str:
    for candidate in [given, os.environ.get("PYBASIN_PYTHON"), shutil.which("python3.12"),
                      *sorted(Path.home().glob(".pyenv/versions/3.12*/bin/python3.12"))]:
        if candidate and Path(candidate).exists():
            return str(candidate)
    raise SystemExit("--pybasin needs Python 3.12 (pybasin requires >= 3.12): pass --python312 PATH")


def pybasin_venv(python: str) -> Path:
    venv = ROOT / "build" / "pybasin-venv"
    exe = venv / "bin" / "python"
    if not exe.exists() or subprocess.run([str(exe), "-c", "import pybasin"], capture_output=True).returncode:
        print(f"creating {venv} with {python} and installing {PYBASIN} (torch included: a large download)",
              flush=True)
        subprocess.run([python, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(exe), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", PYBASIN],
                       check=True)
    return exe


def bench_pybasin(n: int, python: str | None, repeat: int) -> float | None:
    """The package's ``run_batch`` and each pybasin configuration, interleaved: every round
    runs both, in alternating order, ``repeat`` rounds; min and median of each. Returns the
    package / fastest pybasin ratio (min times) at identical labels."""
    s = build_system(load_experiment("pendulum"))
    d = disturbances(s, n)
    y0 = np.repeat(s.start_state[None, :], n, axis=0)
    s.apply_disturbance(y0, d)
    ours = outcomes(s.run_batch(d))
    task = ROOT / "build" / "pybasin_task.npz"
    v = s.values
    np.savez(task, y0=y0, dt=s.dt, t_max=s.t_max, damping=v["damping"], mass=v["mass"], length=v["length"],
             gravity=v["gravity"])
    exe = pybasin_venv(python312(python))
    peer = subprocess.Popen([str(exe), str(Path(__file__).with_name("pybasin_peer.py")), str(task)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    labels = json.loads(peer.stdout.readline())

    def pybasin(index: int) -> tuple[float, np.ndarray]:
        peer.stdin.write(f"{index}\n")
        peer.stdin.flush()
        row = json.loads(peer.stdout.readline())
        time.sleep(0.2)     # torch's idle threads spin a while after a batch: not on the package's time
        return row["seconds"], np.array(row["recovered"])

    def package() -> float:
        t = time.perf_counter()
        s.run_batch(d)
        return time.perf_counter() - t

    print(f"\npendulum, {n} trials (dt {s.dt}), the package and pybasin interleaved, order alternated, "
          f"{repeat} rounds each; load average {os.getloadavg()[0]:.2f}")
    print(f"  {'pybasin configuration':52s} {'min s':>8s} {'median s':>8s} {'package min':>11s} "
          f"{'median':>8s} {'ratio min':>9s} {'median':>7s}  labels identical")
    best = None
    try:
        for index, label in enumerate(labels):
            mine, theirs, same = [], [], True
            for r in range(repeat):
                if r % 2:
                    seconds, recovered = pybasin(index)
                    mine.append(package())
                else:
                    mine.append(package())
                    seconds, recovered = pybasin(index)
                theirs.append(seconds)
                same = same and np.array_equal(recovered, ours)
            p_min, p_med, b_min, b_med = min(mine), statistics.median(mine), min(theirs), statistics.median(theirs)
            print(f"  {label:52s} {b_min:8.3f} {b_med:8.3f} {p_min:11.4f} {p_med:8.4f} {b_min / p_min:9.1f} "
                  f"{b_med / p_med:7.1f}  {same}" + ("" if same else f" ({int((recovered != ours).sum())} differ)"),
                  flush=True)
            if same and (best is None or b_min < best[0]):
                best = (b_min, p_min, b_med, p_med)
    finally:
        peer.stdin.write("\n")
        peer.stdin.flush()
        peer.wait(timeout=60)
    if best is None:
        print("  -> no pybasin configuration gave identical labels")
        return None
    print(f"  -> fastest pybasin at identical labels / package: {best[0] / best[1]:.1f}x (min times), "
          f"{best[2] / best[3]:.1f}x (medians) (goal >= 5x)")
    return best[0] / best[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=20000, help="trials per system (cloth: a hundredth)")
    ap.add_argument("--single", type=int, default=300, help="run_trial calls per system (cloth: a hundredth)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--systems", nargs="*", default=SYSTEMS)
    ap.add_argument("--pybasin", action="store_true", help="also the peer comparison with pybasin (own venv)")
    ap.add_argument("--python312", help="the Python 3.12 for pybasin's venv")
    ap.add_argument("--grids", action="store_true", help="also the pendulum grids on 1 and 2 workers")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; {args.trials} trials per system (cloth {args.trials // 100}), "
          f"best of >= {args.repeat} rounds, package and reference interleaved")
    print(f"{'system':16s} {'dt':>6s} {'steps':>6s} {'package/s':>10s} {'reference/s':>11s} {'pkg/ref time':>12s} "
          f"{'ns/step':>8s} {'run_trial/s':>11s} {'same':>5s}")
    worst = 0.0
    for name in args.systems:
        scale = 100 if name == "cloth" else 1
        r = bench_system(name, max(1, args.trials // scale), max(1, args.single // scale), args.repeat)
        worst = max(worst, r["ratio"])
        print(f"{name:16s} {r['dt']:6g} {r['steps_per_trial']:6.0f} {r['package']:10.0f} {r['reference']:11.0f} "
              f"{r['ratio']:12.2f} {r['ns_per_step']:8.1f} {r['single']:11.0f} {str(r['same']):>5s}", flush=True)
        if not r["same"]:
            raise SystemExit(f"{name}: the package and the reference kernel decided differently")
    print(f"worst package / reference time {worst:.2f} (goal <= 1.1): {'met' if worst <= 1.1 else 'NOT met'}; "
          f"load average now {os.getloadavg()[0]:.2f}")
    ratio = bench_pybasin(args.trials, args.python312, args.repeat) if args.pybasin else None
    speedups = {}
    if args.grids:
        import bench_workers as workers

        print(f"\npendulum grids, 1 and 2 workers interleaved, medians, wall s from pool creation to the map "
              f"({workers.load()}):")
        print("| run | 1 worker | 2 workers | ratio | trials slower | load | idle cores | every repeat (1 | 2)")
        for resolution in (150, 400):
            t1, t2 = workers.side_by_side(f"grid pendulum {resolution}x{resolution}",
                                          functools.partial(workers.grid_once, "pendulum", resolution), args.repeat,
                                          0.0, 0.0)
            speedups[resolution] = t1 / t2
    print(f"\nsummary: worst package/reference {worst:.2f} (goal <= 1.1)"
          + ("" if ratio is None else f"; pybasin / package {ratio:.1f}x (goal >= 5)")
          + "".join(f"; grid {r}x{r} 1 -> 2 workers {v:.2f}x" for r, v in speedups.items())
          + (" (goals >= 1.7 on 400x400, >= 1 on 150x150)" if speedups else "") + "; labels identical throughout "
          f"(checked); load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
