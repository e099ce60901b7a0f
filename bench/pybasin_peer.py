"""The pendulum task of bench_ode.py in pybasin 0.2 (run by bench_ode.py --pybasin inside its
own Python 3.12 venv), as a peer that times one configuration per request, so bench_ode.py
can interleave it with the package's runs.

The same disturbed start states (from the task file), the same equations and horizon t_max,
integrated by pybasin's solvers on the CPU, one batch of all trials. A trial is labelled
recovered when it ends hanging (|theta| < 1 rad at t_max; over the top it ends near +-2 pi),
the classification the package's rule gives on this task. Caching off.

Protocol (lines): it prints the configurations as one JSON list, then for each line
``<index>`` read from stdin runs that configuration once and prints ``{"seconds": s,
"recovered": [...]}``; an empty line or end of input ends it.
"""

import json
import sys
import time

import numpy as np
import torch
from pybasin.solvers import TorchDiffEqSolver
from pybasin.solvers.torch_ode_system import ODESystem


class Pendulum(ODESystem):
    def params_to_array(self):
        return torch.tensor(list(self.params.values()), dtype=torch.float64)   # pybasin's default is float32

    def ode(self, t, y, p):
        theta, omega = y[..., 0], y[..., 1]
        c_over_i, g_over_l = p[..., 0], p[..., 1]
        return torch.stack([omega, -c_over_i * omega - g_over_l * torch.sin(theta)], dim=-1)


def main() -> None:
    task = np.load(sys.argv[1])
    y0 = torch.tensor(task["y0"], dtype=torch.float64)
    t_max, dt = float(task["t_max"]), float(task["dt"])
    inertia = float(task["mass"]) * float(task["length"]) ** 2
    ode = Pendulum({"c_over_i": float(task["damping"]) / inertia, "g_over_l": float(task["gravity"] / task["length"])})
    steps = round(t_max / dt)
    configs = [("dopri5 rtol 1e-8 atol 1e-6 (defaults)", {"method": "dopri5"}, 2),
               ("dopri5 rtol 1e-6 atol 1e-6", {"method": "dopri5", "rtol": 1e-6, "atol": 1e-6}, 2),
               ("dopri5 rtol 1e-4 atol 1e-4", {"method": "dopri5", "rtol": 1e-4, "atol": 1e-4}, 2),
               ("dopri5 rtol 1e-3 atol 1e-3", {"method": "dopri5", "rtol": 1e-3, "atol": 1e-3}, 2),
               ("bosh3 rtol 1e-3 atol 1e-3", {"method": "bosh3", "rtol": 1e-3, "atol": 1e-3}, 2),
               (f"rk4 on a {dt:g} s grid (the package's dt)", {"method": "rk4"}, steps + 1)]
    solvers = [TorchDiffEqSolver(t_span=(0.0, t_max), t_steps=t_steps, device="cpu", cache_dir=None, **kw)
               for _, kw, t_steps in configs]
    print(json.dumps([label + f", {torch.get_num_threads()} threads" for label, _, _ in configs]), flush=True)
    for line in sys.stdin:
        if not line.strip():
            break
        solver = solvers[int(line)]
        t0 = time.perf_counter()
        _, ys = solver.integrate(ode, y0)
        seconds = time.perf_counter() - t0
        final = ys[-1].numpy()
        print(json.dumps({"seconds": seconds, "recovered": (np.abs(final[:, 0]) < 1.0).tolist()}), flush=True)


if __name__ == "__main__":
    main()
