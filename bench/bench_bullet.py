"""pybullet systems, measured side by side in one run (ratios, not absolute goals):

1. steps/s of the framework's Laikago trial loop vs a bare pybullet loop doing the same
   restore, control, push, stepping and outcome reads for the same number of steps, over a
   grid of laikago_push trials (goal: framework >= 0.9x bare), for both control modes
   (position at dt = 1/240, torque at dt = 1/500 where it is stable);
2. a trial reset (restoreState + re-applying dynamics and motors) vs a fresh world load;
3. wall time of one minRad run on laikago_push with 1 vs 2 worker processes (goal >= 1.8x),
   and of a brute-force grid batch (no stop on failure) with 1 vs 2 workers.

    ./run.sh -- python bench/bench_bullet.py [--quick] [--repeats N]
"""

from __future__ import annotations

import argparse
import faulthandler
import functools
import statistics
import time

import numpy as np
import pybullet
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from robustness_ros.core.evaluation import ExperimentSystemFactory, ProcessPool
from robustness_ros.core.minrad.run import run_experiment_minrad
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.systems import build_system

print = functools.partial(print, flush=True)  # noqa: A001  (progress visible through pipes)


def trial_set(system, n: int) -> np.ndarray:
    """An n x n grid over laikago_push's D: the mix of recovering and falling trials minRad runs."""
    u = np.linspace(-1.0, 1.0, n)
    return system.space.to_physical(np.array([(a, b) for a in u for b in u]))


def bare_trial(system, push: np.ndarray, steps: int) -> None:
    """The same world, restore, motors, push and outcome reads as a framework trial, written as
    a plain pybullet loop that runs exactly ``steps`` steps."""
    c, body, plane = system.world.client, system.robot.body, system.plane
    ctrl = system.controller
    joints, n = system.robot.joints, len(system.robot.joints)
    feet = system.feet
    push_steps = round(system.settings["push_duration"] / system.dt)
    force = [float(push[0]), float(push[1]), 0.0]
    c.restoreState(stateId=system._state_id)
    system.robot.apply_dynamics()
    if ctrl.mode == "position":
        c.setJointMotorControlArray(body, joints, pybullet.POSITION_CONTROL, targetPositions=list(ctrl.target),
                                    targetVelocities=[0.0] * n, forces=[ctrl.max_force] * n,
                                    positionGains=[ctrl.position_gain] * n, velocityGains=[ctrl.velocity_gain] * n)
    else:
        c.setJointMotorControlArray(body, joints, pybullet.VELOCITY_CONTROL, forces=[0.0] * n)
    pos = c.getBasePositionAndOrientation(body)[0]
    for i in range(steps):
        if i < push_steps:
            c.applyExternalForce(body, -1, force, pos, pybullet.WORLD_FRAME)
        if ctrl.mode == "torque":
            st = c.getJointStates(body, joints)
            q = np.array([s[0] for s in st])
            qd = np.array([s[1] for s in st])
            tau = np.clip(ctrl.kp * (ctrl.target - q) - ctrl.kd * qd, -ctrl.max_force, ctrl.max_force)
            c.setJointMotorControlArray(body, joints, pybullet.TORQUE_CONTROL, forces=list(tau))
        c.stepSimulation()
        pos, orn = c.getBasePositionAndOrientation(body)
        c.getBaseVelocity(body)
        roll, pitch, _ = c.getEulerFromQuaternion(orn)
        if pos[2] < 0.2 or abs(roll) > 0.8 or abs(pitch) > 0.8:
            break
        if any(cp[3] not in feet and cp[8] <= 0 for cp in c.getContactPoints(bodyA=body, bodyB=plane)):
            break


def loop_ratio(overrides: dict, grid: int, repeats: int) -> tuple[float, float, float, int]:
    """Framework vs bare steps/s over the same trials (interleaved, so load hits both alike);
    the bare loop runs each trial for as many steps as the framework needed to decide it."""
    system = build_system(load_experiment("laikago_push", overrides))
    pushes = trial_set(system, grid)
    fw, bare, total = [], [], 0
    for _ in range(repeats):
        steps = wall_fw = wall_bare = 0
        for push in pushes:
            t0 = time.perf_counter()
            r = system.run_trial(push)
            t1 = time.perf_counter()
            n = round(r.sim_duration / system.dt)
            bare_trial(system, push, n)
            t2 = time.perf_counter()
            steps += n
            wall_fw += t1 - t0
            wall_bare += t2 - t1
        fw.append(steps / wall_fw)
        bare.append(steps / wall_bare)
        total = steps
    system.close()
    f, b = statistics.median(fw), statistics.median(bare)
    return f, b, f / b, total


def reset_costs(repeats: int) -> tuple[float, float]:
    system = build_system(load_experiment("laikago_push"))
    t0 = time.perf_counter()
    for _ in range(repeats * 50):
        system.world.restore(system._state_id)
    restore = (time.perf_counter() - t0) / (repeats * 50)
    t0 = time.perf_counter()
    for _ in range(repeats):
        c = BulletClient(connection_mode=pybullet.DIRECT)
        c.setAdditionalSearchPath(pybullet_data.getDataPath())
        c.loadURDF("plane.urdf")
        c.loadURDF("laikago/laikago_toes_zup.urdf", [0, 0, 0.5])
        c.disconnect()
    fresh = (time.perf_counter() - t0) / repeats
    system.close()
    return restore, fresh


def pool_times(samples: int, iterations: int, grid: int) -> dict:
    exp = load_experiment("laikago_push")
    factory = ExperimentSystemFactory.from_experiment(exp)
    values = exp.parameters.defaults()
    u = np.linspace(-1, 1, grid)
    nodes = exp.space.to_physical(np.array([(a, b) for a in u for b in u]))
    out = {}
    for workers in (1, 2):
        with ProcessPool(workers) as pool:
            pool.evaluate(factory, np.zeros((workers, 2)), parameters=values, stop_on_failure=False)  # build
            t0 = time.perf_counter()
            result = run_experiment_minrad(exp, pool, samples=samples, iterations=iterations, seed=0)
            out[("minrad", workers)] = (time.perf_counter() - t0, result.radius, result.simulations_total)
            t0 = time.perf_counter()
            ev = pool.evaluate(factory, nodes, parameters=values, stop_on_failure=False)
            busy = sum(r.wall_duration for r in ev.results)     # CPU time the trials got, summed
            out[("grid", workers)] = (time.perf_counter() - t0, busy, len(nodes))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials and repeats (about 1 min)")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--watchdog", type=float, default=900.0,
                    help="s; dump every thread's stack and exit if the bench is still running")
    args = ap.parse_args(argv)
    faulthandler.dump_traceback_later(args.watchdog, exit=True)
    repeats = args.repeats or (2 if args.quick else 5)
    grid = 3 if args.quick else 5

    print(f"1. trial loop, steps/s over a {grid}x{grid} grid of laikago_push trials (median of interleaved repeats)")
    for label, ov in [("position, dt=1/240", {"system.dt": 1 / 240, "system.settings.control_mode": "position",
                                              "parameters": None}),
                      ("torque,   dt=1/500", {"parameters": None})]:      # the experiment as configured
        f, b, ratio, steps = loop_ratio(ov, grid, repeats)
        dt = 0.002 if "torque" in label else 1 / 240
        print(f"   {label}: framework {f:8.0f}  bare {b:8.0f}  ratio {ratio:.2f}x (goal >= 0.9)"
              f"   sim s per wall s: {f * dt:.1f}   ({steps} steps per repeat)")

    restore, fresh = reset_costs(repeats)
    print(f"2. reset: restoreState + re-apply {restore * 1e6:.0f} us   fresh client + load {fresh * 1e3:.1f} ms"
          f"   ratio {fresh / restore:.0f}x")

    samples, iterations, nodes = (4, 4, 5) if args.quick else (16, 6, 9)
    times = pool_times(samples, iterations, nodes)
    for what in ("minrad", "grid"):
        t1, t2 = times[(what, 1)][0], times[(what, 2)][0]
        extra = ""
        if what == "minrad":
            extra = (f"   R* {times[(what, 1)][1]:.4f} / {times[(what, 2)][1]:.4f},"
                     f" simulations {times[(what, 1)][2]} / {times[(what, 2)][2]}")
        else:
            # on a shared machine two workers get less than two cores: the summed trial wall
            # time grows by this factor, which bounds the speed-up at 2 / factor
            slow = times[(what, 2)][1] / times[(what, 1)][1]
            extra = (f"   {times[(what, 1)][2]} trials; trials ran {slow:.2f}x slower side by side"
                     f" -> best possible here {2 / slow:.2f}x")
        print(f"3. {what:6s} 1 worker {t1:6.2f} s   2 workers {t2:6.2f} s   speed-up {t1 / t2:.2f}x (goal >= 1.8){extra}")


if __name__ == "__main__":
    main()
