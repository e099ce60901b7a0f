#!/usr/bin/env python3
"""An external simulator for minRad, written against docs/simulator_contract.md only.

A damped pendulum (point mass on a massless rod, joint viscous damping) integrated here, in
plain Python: the same physics, integrator and decision as robustness_ros's built-in
``pendulum`` experiment (classical RK4 with the same operations in the same order, settling
onto the hanging fixed point, recovery = RMSE to it below ``eps`` for ``window`` s, failure =
over the top), so minRad over the ros backend finds the built-in's R* for the same seed.
Nothing of robustness_ros is imported: only rclpy and the message package.

It offers ``<node>/evaluate`` (robustness_interfaces/srv/Evaluate): a disturbance in
physical units by dimension name (``angle`` rad, ``velocity`` rad/s) applied to the settled
state, simulated to its outcome; and ``<node>/reset`` (std_srvs/Trigger): apply the current
parameters (``mass``, ``length``, ``gravity``, ``damping``, ``dt``, ``t_max``: its design) and
settle again. Measure it with examples/pendulum_sim.yaml:

    python3 examples/pendulum_sim_node.py            # node /pendulum_sim
    ros2 action send_goal /minrad robustness_interfaces/action/MinRad \\
        "{experiment: examples/pendulum_sim.yaml, samples: 8, iterations: 5, seed: 1}"
"""

from __future__ import annotations

import math
import time

import rclpy
from rclpy.node import Node
from std_srvs.srv import Trigger

from robustness_interfaces.msg import TrialOutcome
from robustness_interfaces.srv import Evaluate

DIMENSIONS = {"angle": 0, "velocity": 1}  # disturbance name -> state entry it offsets
SETTINGS = {"mass": 1.0, "length": 1.0, "gravity": 9.81, "damping": 1.0, "dt": 0.04, "t_max": 40.0}


class Pendulum:
    """m l^2 theta'' = -c theta' - m g l sin(theta); theta = 0 hangs down."""

    def __init__(self, mass=1.0, length=1.0, gravity=9.81, damping=1.0, dt=0.04, t_max=40.0, max_angle=math.pi,
                 eps=0.01, window=1.0, settle_time=60.0, initial_angle=0.1, expected=(0.0, 0.0),
                 expected_tolerance=0.01):
        inertia = mass * length ** 2
        self.p0, self.p1 = damping / inertia, gravity / length
        self.dt, self.max_angle, self.eps = dt, max_angle, eps
        self.max_steps = int(round(t_max / dt))
        self.window = max(1, int(round(window / dt)))
        self.state = self._settle((initial_angle, 0.0), int(round(settle_time / dt)))
        error = _rms(self.state[0] - expected[0], self.state[1] - expected[1])
        self.warnings = [] if error <= expected_tolerance else [
            f"settled at {self.state}, not the expected {list(expected)} (RMSE {error:.3g} > {expected_tolerance})"]

    def rhs(self, theta, omega):
        return omega, -self.p0 * omega - self.p1 * math.sin(theta)

    def step(self, y0, y1):
        """One classical RK4 step (the operations and their order of the built-in's)."""
        dt = self.dt
        h, c = 0.5 * dt, dt / 6.0
        a0, a1 = self.rhs(y0, y1)
        b0, b1 = self.rhs(y0 + h * a0, y1 + h * a1)
        c0, c1 = self.rhs(y0 + h * b0, y1 + h * b1)
        d0, d1 = self.rhs(y0 + dt * c0, y1 + dt * c1)
        return (y0 + c * (a0 + 2.0 * b0 + 2.0 * c0 + d0), y1 + c * (a1 + 2.0 * b1 + 2.0 * c1 + d1))

    def _settle(self, y, steps):
        """Run undisturbed until rate and its change stay below eps for ``window`` steps, then
        on until both are below 1e-4 eps (trials start on the equilibrium itself)."""
        f = self.rhs(*y)
        change = (math.inf, math.inf)
        quiet, found = 0, -1
        for k in range(steps + 1):
            if k > 0:
                g = self.rhs(*y)
                change = ((g[0] - f[0]) / self.dt, (g[1] - f[1]) / self.dt)
                f = g
            if found < 0:
                quiet = quiet + 1 if _rms(*f) < self.eps and _rms(*change) < self.eps else 0
                if quiet >= self.window:
                    found = k
            if found >= 0 and (k == steps or (_rms(*f) < 1e-4 * self.eps and _rms(*change) < 1e-4 * self.eps)):
                break
            if k < steps:
                y = self.step(*y)
        if found < 0:
            raise RuntimeError(f"no fixed point within {steps * self.dt} s")
        return y

    def trial(self, offset):
        """(recovered, reason, simulated seconds) of the settled state plus ``offset``."""
        y0, y1 = self.state[0] + offset[0], self.state[1] + offset[1]
        ref0, ref1 = self.state
        inside, k = 0, 0
        while True:
            if not (math.isfinite(y0) and math.isfinite(y1)):
                return False, "nan", k * self.dt
            if abs(y0) > self.max_angle:
                return False, "over_the_top", k * self.dt
            a, b = y0 - ref0, y1 - ref1
            d = math.sqrt((a * a + b * b) / 2)
            inside = inside + 1 if d < self.eps else 0
            if inside >= self.window:
                return True, "", k * self.dt
            if k >= self.max_steps:
                return False, "timeout", k * self.dt
            y0, y1 = self.step(y0, y1)
            k += 1


def _rms(a, b):
    return math.sqrt((a * a + b * b) / 2)


class PendulumSim(Node):
    """``~/evaluate``: one trial per request; ``~/reset``: the current parameters, settled."""

    def __init__(self):
        super().__init__("pendulum_sim")
        for name, default in SETTINGS.items():
            self.declare_parameter(name, default)
        self.pendulum = self._build()
        self.create_service(Evaluate, "~/evaluate", self.evaluate)
        self.create_service(Trigger, "~/reset", self.reset)
        self.get_logger().info(f"settled at {self.pendulum.state}; serving {self.get_fully_qualified_name()}/evaluate")

    def _build(self) -> Pendulum:
        return Pendulum(**{name: float(self.get_parameter(name).value) for name in SETTINGS})

    def reset(self, request, response):
        """Rebuild from the parameters as they are now (``ros2 param set``) and settle again;
        a design that cannot settle is refused and the previous one kept."""
        try:
            self.pendulum = self._build()
        except (RuntimeError, ValueError, ZeroDivisionError) as exc:
            response.success, response.message = False, f"{type(exc).__name__}: {exc}"
            return response
        response.success = True
        response.message = f"settled at {list(self.pendulum.state)}"
        return response

    def evaluate(self, request, response):
        names, values = list(request.disturbance.names), list(request.disturbance.values)
        if len(names) != len(values) or sorted(names) != sorted(DIMENSIONS):
            response.success = False
            response.message = f"disturbance: expected values for {sorted(DIMENSIONS)}, got names {names}"
            return response
        offset = [0.0, 0.0]
        for name, value in zip(names, values, strict=True):
            offset[DIMENSIONS[name]] = value
        start = time.perf_counter()
        recovered, reason, sim = self.pendulum.trial(offset)
        response.outcome = TrialOutcome(names=names, physical=values, recovered=recovered, reason=reason,
                                        sim_duration=sim, wall_duration=time.perf_counter() - start)
        response.warnings = self.pendulum.warnings
        response.success = True
        return response


def main():
    rclpy.init()
    node = PendulumSim()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
