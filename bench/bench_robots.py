"""The push experiments' robots side by side in physical units, with a capture-point estimate
beside each measured critical push, so a reader sees which differences are physics.

For each experiment and engine: the settled robot's mass M, centre-of-mass height h and the
distance d from its ground projection to the edge of the feet's support polygon along +x,
-x, +y, -y; the capture-point estimate of the critical push in each direction (the push whose
velocity change dv = F T / M puts the capture point dv sqrt(h / g) on that edge: dv = d
sqrt(g / h), i.e. F = M d sqrt(g / h) / T for a push of T s), the friction limit mu M g, and
the measured critical push along each axis (bisection of the force to 1 N, every step a
simulated trial). With ``--cli``, also ``robustness minrad NAME`` at the experiment's defaults
as a user runs it (its own process, wall time, both ends of R*). The numbers go to
docs/robots.md.

    ./run.sh -- python bench/bench_robots.py [--experiments laikago_push a1_push ...] [--engines pybullet mujoco]
        [--cli] [--json out.json]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import subprocess
import sys
import time

import numpy as np

from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

print = functools.partial(print, flush=True)  # noqa: A001

EXPERIMENTS = ["laikago_push", "a1_push", "aliengo_push", "mini_cheetah_push", "vision60_push"]
DIRECTIONS = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+y": (0.0, 1.0), "-y": (0.0, -1.0)}
G = 9.81


def standing(system) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass (kg), whole-body centre of mass (3,) and the feet's ground points (n, 2) of the
    settled robot, read from its engine."""
    feet = system.layout.feet
    if hasattr(system, "world"):                       # pybullet
        c, body = system.world.client, system.robot.body
        system.world.restore(system._state_id)
        masses = [c.getDynamicsInfo(body, link)[0] for link in range(-1, len(system.robot.link_names))]
        points = [c.getBasePositionAndOrientation(body)[0]]
        points += [c.getLinkState(body, link)[0] for link in range(len(system.robot.link_names))]
        com = np.average(np.array(points), axis=0, weights=masses)
        toes = [c.getLinkState(body, system.robot.link_names.index(f), computeForwardKinematics=True)[4] for f in feet]
        return float(sum(masses)), com, np.array(toes)[:, :2]
    import mujoco

    m = system.robot.model
    d = system.robot.set_state(system._start, system._scratch)
    mujoco.mj_forward(m, d)
    root = system.robot.body_ids[0]
    toes = np.array([d.xpos[m.body(f).id][:2] for f in feet])
    return float(m.body_subtreemass[root]), d.subtree_com[root].copy(), toes


def hull(points: np.ndarray) -> np.ndarray:
    """The convex hull of 2-D points, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(map(tuple, points))

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def _turn(o, a, b) -> float:
    """z of (a - o) x (b - o): > 0 for a left turn."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def edge_distance(polygon: np.ndarray, origin: np.ndarray, direction) -> float:
    """How far from ``origin`` along the unit ``direction`` the polygon's boundary is."""
    u = np.asarray(direction, dtype=float)
    best = np.inf
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        m = np.column_stack([u, a - b])
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        t, s = np.linalg.solve(m, a - origin)
        if t > 0 and -1e-9 <= s <= 1 + 1e-9:
            best = min(best, t)
    return float(best)


def critical_push(system, direction, upper: float, tolerance: float = 1.0) -> float | None:
    """The smallest force (N) along ``direction`` that the robot does not recover from, to
    ``tolerance`` (None: it recovers at ``upper``)."""
    d = np.asarray(direction, dtype=float)
    if system.run_trial(d * upper).recovered:
        return None
    lo, hi = 0.0, upper
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if system.run_trial(d * mid).recovered else (lo, mid)
    return hi


def measure(name: str) -> dict:
    exp = load_experiment(name, {"parameters": None})
    system = build_system(exp)
    try:
        t0 = time.perf_counter()
        mass, com, toes = standing(system)
        polygon = hull(toes)
        h, push_time = float(com[2]), system.settings["push_duration"]
        mu = system.settings["foot_friction"]
        row = {"experiment": name, "mass": mass, "com": com.tolist(), "feet": toes.tolist(), "push_duration": push_time,
               "friction_limit": mu * mass * G, "directions": {}}
        for key, u in DIRECTIONS.items():
            d = edge_distance(polygon, com[:2], u)
            dv = d * np.sqrt(G / h)
            force = critical_push(system, u, 4.0 * exp.space.dimensions[0].upper)
            row["directions"][key] = {"edge": d, "cp_impulse_per_kg": dv, "cp_force": mass * dv / push_time,
                                      "critical_force": force,
                                      "critical_impulse_per_kg": None if force is None else force * push_time / mass}
        row["wall"] = time.perf_counter() - t0
        return row
    finally:
        system.close()


def cli_minrad(name: str) -> dict:
    """``robustness minrad NAME`` at the defaults in a process of its own: wall time and result."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", name, "--json", "--quiet",
                           "--log-mode", "off"], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    result = json.loads(done.stdout)
    return {"wall": wall, "r_hi": result["radius_upper"], "r_lo": result["radius"],
            "critical": result["closest_failure"], "simulations": result["simulations"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiments", nargs="+", default=EXPERIMENTS)
    ap.add_argument("--engines", nargs="+", default=["pybullet", "mujoco"])
    ap.add_argument("--cli", action="store_true", help="also time `robustness minrad NAME` at the defaults")
    ap.add_argument("--json", help="write the numbers here")
    args = ap.parse_args()
    print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    rows = []
    for name in args.experiments:
        for engine in args.engines:
            row = measure(name if engine == "pybullet" else f"{name}_mujoco")
            row["engine"] = engine
            rows.append(row)
            print(f"\n{name} on {engine}: M {row['mass']:.2f} kg, CoM height {row['com'][2]:.3f} m, CoM x "
                  f"{row['com'][0]:+.3f} y {row['com'][1]:+.4f} m, mu M g {row['friction_limit']:.0f} N "
                  f"({row['wall']:.1f} s)")
            for key, d in row["directions"].items():
                measured = "recovers at 4x the bound" if d["critical_force"] is None else (
                    f"{d['critical_force']:.0f} N ({d['critical_impulse_per_kg']:.2f} N s/kg)")
                print(f"   {key}: edge {d['edge']:.3f} m, capture point {d['cp_force']:.0f} N "
                      f"({d['cp_impulse_per_kg']:.2f} N s/kg), measured {measured}, "
                      f"measured / estimate {'-' if d['critical_force'] is None else round(d['critical_force'] / d['cp_force'], 2)}")
            if args.cli:
                row["cli"] = cli = cli_minrad(row["experiment"])
                print(f"   robustness minrad {row['experiment']}: {cli['wall']:.1f} s, R* <= {cli['r_hi']:.4f} "
                      f"(lower end {cli['r_lo']:.4f}), critical push {cli['critical']}, {cli['simulations']} sims")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
