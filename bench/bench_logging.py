"""Cost of MCAP trajectory logging: log everything vs log off, side by side in one run.

Part 1, synthetic: a stream of Laikago-shaped trajectories (12 joints, base pose, efforts,
a step every 1/240 s, recorded at the decimation given) written with RunLog(mode="all")
and with mode="trials" (records only): write time per simulated second and bytes per
simulated second.

Part 2, real: the ``laikago_push`` experiment (when its system builds here): the same
disturbances run alternately with logging off (``record=False``, no log) and logging
everything (``record=True`` + ``RunLog(mode="all")``), so drift on a shared machine hits
both; the wall-time ratio is the overhead (goal: <= 10 %).

    ./run.sh -- python bench/bench_logging.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from robustness_ros.core.logs.run_info import make_run_info  # noqa: E402
from robustness_ros.core.logs.writer import RunLog  # noqa: E402
from robustness_ros.core.model.records import TrialRecord  # noqa: E402
from robustness_ros.core.model.system import Trajectory, TrialResult  # noqa: E402

DT = 1 / 240
JOINTS = [f"{leg}_{part}_joint" for leg in ("FR", "FL", "RR", "RL") for part in ("hip", "upper", "lower")]
PYBULLET_STEPS_PER_S = 3500  # Laikago standing, position control, state reads (docs/bullet.md: 3600-4250)


def synthetic_trial(rng, seconds: float, decimation: int) -> Trajectory:
    """Smooth motions plus physics-like noise in the low bits (incompressible, like real states)."""
    t = np.arange(0, seconds, DT * decimation)
    n = len(t)
    phase = rng.uniform(0, 2 * np.pi, 12)
    q = 0.6 * np.sin(2.0 * t[:, None] + phase) + rng.normal(0, 1e-4, (n, 12))
    qd = 1.2 * np.cos(2.0 * t[:, None] + phase) + rng.normal(0, 1e-3, (n, 12))
    tau = 20 * np.sin(3.0 * t[:, None] + phase) + rng.normal(0, 1e-2, (n, 12))
    yaw = 0.05 * t
    pose = np.column_stack([0.1 * t, 0.02 * t, 0.45 + 0.01 * np.sin(5 * t), np.zeros(n), np.zeros(n),
                            np.sin(yaw / 2), np.cos(yaw / 2)]) + rng.normal(0, 1e-5, (n, 7))
    # the link frames a pybullet Laikago records: the base in world, 12 moving links, 4 fixed toes
    links = ["chassis"] + [f"{leg}_{part}" for leg in ("FR", "FL", "RR", "RL") for part in ("hip", "upper", "lower", "toe")]
    parents = ["world"] + [links[0] if k % 4 == 0 else links[k] for k in range(16)]
    angle = np.concatenate([np.column_stack([q[:, 3 * leg:3 * leg + 3], np.zeros(n)]) for leg in range(4)], axis=1)
    rel = np.zeros((n, 17, 7))
    rel[:, 0] = pose
    rel[:, 1:, 0], rel[:, 1:, 2] = 0.05, -0.2
    rel[:, 1:, 4], rel[:, 1:, 6] = np.sin(angle / 2), np.cos(angle / 2)
    return Trajectory(t=t, names=JOINTS, position=q, velocity=qd, base_pose=pose, effort=tau, links=links,
                      link_parents=parents, link_transforms=rel)


def bench_synthetic(trials: int, seconds: float, decimation: int, tmp: Path) -> dict:
    rng = np.random.default_rng(0)
    data = [synthetic_trial(rng, seconds, decimation) for _ in range(trials)]
    out = {}
    for mode in ("trials", "all"):
        path = tmp / f"synthetic-{mode}-{decimation}.mcap"
        t0 = time.perf_counter()
        with RunLog(path, make_run_info("bench", seed=0, command="bench"), mode=mode, names=["push_x", "push_y"]) as log:
            for i, traj in enumerate(data):
                log.trial(TrialRecord(i, 0, 0.5, np.array([0.3, 0.4]), np.array([90.0, 120.0]),
                                      TrialResult(recovered=i % 2 == 0, reason="" if i % 2 == 0 else "base_height",
                                                  sim_duration=seconds, trajectory=traj)))
        wall = time.perf_counter() - t0
        sim = trials * seconds
        steps = sum(len(d) for d in data)
        out[mode] = {"wall": wall, "ms_per_sim_s": 1e3 * wall / sim, "bytes_per_sim_s": path.stat().st_size / sim,
                     "us_per_step": 1e6 * wall / steps}
    return out


def bench_laikago(pairs: int, tmp: Path, decimation: int | None = None) -> dict | None:
    try:
        from robustness_ros.core.model.experiment import load_experiment
        from robustness_ros.core.systems import build_system

        exp = load_experiment("laikago_push", {"log.decimation": decimation} if decimation else None)
        t0 = time.perf_counter()
        system = build_system(exp)
        if exp.parameters.dim:
            system.set_parameters(exp.parameters.defaults())
        build_s = time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001 - the system is developed in parallel; report and skip
        print(f"  laikago_push not available here ({type(exc).__name__}: {exc}); skipped")
        return None
    rng = np.random.default_rng(1)
    space = exp.space
    # a mix of recovering and failing pushes, same for both arms
    radii = rng.uniform(0.2, 0.9, pairs)
    dirs = rng.normal(size=(pairs, space.dim))
    u = dirs / np.linalg.norm(dirs, axis=1, keepdims=True) * radii[:, None]
    phys = [space.to_physical(x) for x in u]
    path = tmp / f"laikago-all-{exp.log.decimation}.mcap"
    off, on, write = [], [], []
    sim_s = 0.0
    outcomes = []
    with RunLog(path, make_run_info(exp, command="bench"), mode="all", decimation=exp.log.decimation,
                max_steps=exp.log.max_steps, dt=exp.system.dt) as log:
        system.run_trial(phys[0], record=False)  # warm-up
        for i in range(pairs):
            for arm in ((0, 1) if i % 2 == 0 else (1, 0)):  # alternate the order too
                if arm == 0:
                    t0 = time.perf_counter()
                    system.run_trial(phys[i], record=False)
                    off.append(time.perf_counter() - t0)
                else:
                    t0 = time.perf_counter()
                    res = system.run_trial(phys[i], record=True)
                    t1 = time.perf_counter()
                    log.trial(TrialRecord(i, 0, float(radii[i]), u[i], phys[i], res))
                    t2 = time.perf_counter()
                    on.append(t2 - t0)
                    write.append(t2 - t1)
                    sim_s += res.sim_duration
                    outcomes.append(res.recovered)
    close = getattr(system, "close", None)
    if close:
        close()
    return {"build_s": build_s, "off": off, "on": on, "write": write, "sim_s": sim_s,
            "bytes": path.stat().st_size, "recovered": sum(outcomes), "pairs": pairs,
            "decimation": exp.log.decimation}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a few seconds: fewer trials")
    parser.add_argument("--no-laikago", action="store_true", help="skip the real Laikago part")
    parser.add_argument("--plot", metavar="PNG", help="save the real Laikago measurement as a figure")
    args = parser.parse_args(argv)
    measured = []
    trials, seconds, pairs = (20, 2.0, 6) if args.quick else (100, 3.0, 24)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        print(f"synthetic Laikago-shaped stream: {trials} trials x {seconds} s simulated, 12 joints, base pose, "
              f"efforts, 240 Hz")
        print(f"  {'decimation':>10} {'mode':>7} {'write ms/sim s':>15} {'us/step':>8} {'KiB/sim s':>10} "
              f"{'vs sim cost*':>12}")
        sim_ms_per_sim_s = 1e3 * 240 / PYBULLET_STEPS_PER_S
        for decimation in (1, 4):
            res = bench_synthetic(trials, seconds, decimation, tmp)
            for mode in ("trials", "all"):
                r = res[mode]
                per_step = f"{r['us_per_step']:.2f}" if mode == "all" else "-"
                print(f"  {decimation:>10} {mode:>7} {r['ms_per_sim_s']:>15.3f} {per_step:>8} "
                      f"{r['bytes_per_sim_s'] / 1024:>10.1f} {r['ms_per_sim_s'] / sim_ms_per_sim_s:>11.1%}")
        print(f"  * write time relative to {sim_ms_per_sim_s:.1f} ms of pybullet per simulated second "
              f"({PYBULLET_STEPS_PER_S} steps/s); estimate, see the real measurement below")
        if args.no_laikago:
            return 0
        print(f"\nreal laikago_push, {pairs} disturbances, each run with logging off and with mode=all "
              f"(alternating):")
        for decimation in ((None,) if args.quick else (None, 1)):
            lk = bench_laikago(pairs, tmp, decimation)
            if lk is None:
                return 0
            off, on, write = sum(lk["off"]), sum(lk["on"]), sum(lk["write"])
            which = "as configured" if decimation is None else "overridden"
            print(f"  log decimation {lk['decimation']} ({which}); system built and settled in {lk['build_s']:.2f} s; "
                  f"{lk['recovered']}/{lk['pairs']} recovered")
            print(f"    wall per trial: off {1e3 * off / pairs:.1f} ms, all {1e3 * on / pairs:.1f} ms "
                  f"(of which log write {1e3 * write / pairs:.2f} ms)")
            med = statistics.median(b / a for a, b in zip(lk["off"], lk["on"], strict=True))
            print(f"    overhead all/off: total {on / off - 1:+.1%}, median per trial {med - 1:+.1%} "
                  f"(log write alone {write / off:.1%}; the rest is the system recording its states)")
            print(f"    log size: {lk['bytes'] / 1024:.0f} KiB for {lk['sim_s']:.1f} simulated s = "
                  f"{lk['bytes'] / lk['sim_s'] / 1024:.1f} KiB per simulated second")
            measured.append(lk)
    if args.plot and measured:
        print(f"\nfigure: {plot(measured, args.plot)}")
    return 0


def plot(measured: list[dict], out: str) -> str:
    """Wall time per trial with logging off and with everything logged, per decimation, and the
    log size per simulated second."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, size) = plt.subplots(1, 2, figsize=(8.4, 3.2), gridspec_kw={"width_ratios": [2, 1]})
    labels = [f"decimation {lk['decimation']}" for lk in measured]
    x = np.arange(len(measured))
    off = [1e3 * sum(lk["off"]) / lk["pairs"] for lk in measured]
    write = [1e3 * sum(lk["write"]) / lk["pairs"] for lk in measured]
    record = [1e3 * (sum(lk["on"]) - sum(lk["write"])) / lk["pairs"] for lk in measured]
    ax.bar(x - 0.2, off, 0.38, label="log off", color="0.6")
    ax.bar(x + 0.2, record, 0.38, label="log all: simulate + record", color="tab:blue")
    ax.bar(x + 0.2, write, 0.38, bottom=record, label="log all: write", color="tab:orange")
    for i, lk in enumerate(measured):
        overhead = sum(lk["on"]) / sum(lk["off"]) - 1
        ax.text(x[i] + 0.2, record[i] + write[i], f"{overhead:+.1%}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, labels)
    ax.set_ylabel("wall time per trial [ms]")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"laikago_push, {measured[0]['pairs']} pushes, each logged off and all", fontsize=9)
    size.bar(x, [lk["bytes"] / lk["sim_s"] / 1024 for lk in measured], 0.5, color="tab:green")
    size.set_xticks(x, labels)
    size.set_ylabel("log size [KiB per simulated s]")
    size.set_title("size (joint states, base pose, /tf)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


if __name__ == "__main__":
    sys.exit(main())
