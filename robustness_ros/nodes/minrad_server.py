"""minrad_server: the ``MinRad`` action over a shared pool of simulator worker processes.

A goal names an experiment and optional overrides; the core validates it (an invalid goal
ends ABORTED at once with a message naming the field), runs minRad through the pool and
logs the run. The server publishes feedback every finished trial (throttled) and every
iteration and honours cancel (returning the partial bracket). Several goals at once share
the one pool of ``workers`` processes. No algorithm lives here.

    ros2 run robustness_ros minrad_server --ros-args -p workers:=2
"""

from __future__ import annotations

import time

from robustness_interfaces.action import MinRad

from ..core.evaluation.pools import open_pool
from ..core.minrad.run import MinRadRun
from ..core.minrad.settings import RequestError
from ..core.minrad.wording import result_lines
from ..core.model.experiment import LOG_MODES
from . import convert
from .goal_server import RESULT_TIMEOUT, GoalServer
from .parameters import Parameters, one_of, writable_directory
from .runtime import run_node

FEEDBACK_PERIOD = 0.2  # s, at most this often per goal between iterations


class MinRadServer(GoalServer):
    """Serves ``minrad`` (robustness_interfaces/action/MinRad)."""

    def __init__(self):
        super().__init__("minrad_server")
        params = Parameters(self)
        self.workers = params.declare("workers", 2, "simulator worker processes shared by all goals",
                                      integer_range=(1, 256), read_only=True)
        self.backend = params.declare("backend", "process", "evaluation pool backend: process, serial or ray",
                                      read_only=True)
        self.ray_address = params.declare("ray_address", "", "Ray cluster to join with backend ray ('' = local)",
                                          read_only=True)
        params.declare("log_directory", "", "where MCAP logs of the goals that start from now on go "
                       "('' = the experiment's log.directory)", check=writable_directory,
                       apply=lambda v: setattr(self, "log_directory", v))
        params.declare("log_mode", "all", "log mode of the goals that give none, from now on: "
                       "off, trials, failures or all ('' = the experiment's log.mode)",
                       check=one_of(LOG_MODES, empty="the experiment's log.mode"),
                       apply=lambda v: setattr(self, "default_log_mode", v))
        self.trial_timeout = params.declare("trial_timeout", 0.0, "wall-clock seconds after which a hung trial is "
                                            "stopped and counted failed (0 = no limit)", float_range=(0.0, 86400.0),
                                            read_only=True)
        self.result_timeout = params.declare("result_timeout", RESULT_TIMEOUT, "s a finished goal's result stays "
                                             "available to clients (rclpy's default 900)",
                                             integer_range=(1, 86400), read_only=True)
        self.pool = open_pool(self.backend, self.workers, address=self.ray_address or None,
                              trial_timeout=self.trial_timeout or None)
        self.serve(MinRad, "minrad", result_timeout=self.result_timeout)
        self.get_logger().info(f"minrad action server ready ({self.backend} pool, {self.workers} workers)")

    def execute_goal(self, goal_handle):
        log = self.get_logger()
        try:
            request = convert.minrad_request(goal_handle.request)
            request["log_mode"] = request.get("log_mode") or self.default_log_mode or None
            run = MinRadRun.from_request(**request, log_directory=self.log_directory or None,
                                         command=f"MinRad goal {bytes(goal_handle.goal_id.uuid).hex()}")
        except RequestError as exc:
            return self.reject(goal_handle, exc)
        settings = run.settings
        log.info(f"MinRad goal: {run.experiment.name}, {settings.samples} samples x "
                 f"{settings.iterations} iterations, strategy {settings.strategy}, seed {settings.seed}")
        feedback = convert.minrad_feedback(settings)
        last_sent = [0.0]

        def send(force=False):
            now = time.monotonic()
            if force or now - last_sent[0] >= FEEDBACK_PERIOD:
                last_sent[0] = now
                goal_handle.publish_feedback(feedback)

        def on_trial(record):
            convert.add_trial(feedback, record)
            if record.iteration >= 0:
                send()

        def on_iteration(record):
            convert.add_iteration(feedback, record)
            send(force=True)

        try:
            result = run.execute(self.pool, on_trial=on_trial, on_iteration=on_iteration,
                                 should_stop=lambda: self.should_stop(goal_handle))
        except Exception as exc:  # a broken system or pool: the goal fails, the server lives on
            return self.fail(goal_handle, "run failed", exc, log_path=convert.absolute(run.log_path))
        msg = self.finish(goal_handle, convert.minrad_result(result), result.cancelled, "the bracket is partial")
        log.info(f"MinRad {run.experiment.name} after {result.simulations} simulations: "
                 + "; ".join(result_lines(result, [d.unit for d in run.experiment.space.dimensions])))
        return msg

    def close(self) -> None:
        """Close the pool (its worker processes) once no goal uses it."""
        self.pool.close()


def main(args=None):
    return run_node(MinRadServer, args=args, threads=16)


if __name__ == "__main__":
    raise SystemExit(main())
