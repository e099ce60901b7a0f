"""minrad_server: the ``MinRad`` action over a shared pool of simulator worker processes.

A goal names an experiment and optional overrides; the core validates it (an invalid goal
ends ABORTED at once with a message naming the field) and runs minRad through the pool;
the server publishes feedback every finished trial (throttled) and every iteration, honours
cancel (returning the partial bracket) and logs the run. Several goals at once share the
one pool of ``workers`` processes. No algorithm lives here.

    ros2 run robustness_ros minrad_server --ros-args -p workers:=2
"""

from __future__ import annotations

import threading
import time

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile

from robustness_interfaces.action import MinRad

from ..core.minrad.run import MinRadRun, open_pool
from ..core.minrad.settings import RequestError
from . import convert
from .runtime import declare, end_goal, run_node, wait_until_idle

FEEDBACK_PERIOD = 0.2  # s, at most this often per goal between iterations
# goal/result/cancel requests waiting to be taken: rclpy's default keeps 10, so a burst of
# more goals than that silently lost some (the soak test sends 16 at once)
REQUEST_QUEUE = QoSProfile(depth=256)


class MinRadServer(Node):
    """Serves ``minrad`` (robustness_interfaces/action/MinRad)."""

    def __init__(self):
        super().__init__("minrad_server")
        self.workers = declare(self, "workers", 2, "simulator worker processes shared by all goals",
                               integer_range=(1, 256), read_only=True)
        self.backend = declare(self, "backend", "process", "evaluation pool backend: process, serial or ray",
                               read_only=True)
        self.ray_address = declare(self, "ray_address", "", "Ray cluster to join with backend ray ('' = local)",
                                   read_only=True)
        self.log_directory = declare(self, "log_directory", "", "where MCAP logs go ('' = the experiment's log.directory)")
        self.default_log_mode = declare(self, "log_mode", "", "default log mode for goals that give none ('' = experiment)")
        self._stopping = threading.Event()
        self._active = 0  # goals running
        self._active_lock = threading.Lock()
        self.trial_timeout = declare(self, "trial_timeout", 0.0, "wall-clock seconds after which a hung trial is "
                                     "stopped and counted failed (0 = no limit)", float_range=(0.0, 86400.0),
                                     read_only=True)
        self.result_timeout = declare(self, "result_timeout", 900, "s a finished goal's result stays available to "
                                      "clients (rclpy's default 900)",
                                      integer_range=(1, 86400), read_only=True)
        self.pool = open_pool(self.backend, self.workers, address=self.ray_address or None,
                              trial_timeout=self.trial_timeout or None)
        self._server = ActionServer(
            self, MinRad, "minrad",
            execute_callback=self._execute,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _handle: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
            goal_service_qos_profile=REQUEST_QUEUE,
            result_service_qos_profile=REQUEST_QUEUE,
            cancel_service_qos_profile=REQUEST_QUEUE,
            result_timeout=self.result_timeout,
        )
        self.get_logger().info(f"minrad action server ready ({self.backend} pool, {self.workers} workers)")

    # --- goal handling -----------------------------------------------------------------

    def _execute(self, goal_handle):
        goal = goal_handle.request
        with self._active_lock:
            self._active += 1
        try:
            return self._run_goal(goal_handle, goal)
        except Exception:
            if self.context.ok():
                raise
            # shut down mid-goal (SIGINT/SIGTERM end the context first): nobody can be told any more;
            # abort still ends the goal's state, only publishing it fails
            try:
                goal_handle.abort()
            except Exception:
                pass
            return MinRad.Result(success=False, message="server shut down during the goal")
        finally:
            with self._active_lock:
                self._active -= 1

    def _run_goal(self, goal_handle, goal):
        log = self.get_logger()
        try:
            request = convert.minrad_request(goal)
            request["log_mode"] = request.get("log_mode") or self.default_log_mode or None
            run = MinRadRun.from_request(**request, log_directory=self.log_directory or None,
                                         command=f"MinRad goal {bytes(goal_handle.goal_id.uuid).hex()}")
        except RequestError as exc:
            log.warning(f"rejected MinRad goal: goal.{exc}")
            goal_handle.abort()
            return MinRad.Result(success=False, message=f"goal rejected: goal.{exc}")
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

        def should_stop():
            return goal_handle.is_cancel_requested or self._stopping.is_set()

        try:
            result = run.execute(self.pool, on_trial=on_trial, on_iteration=on_iteration, should_stop=should_stop)
        except Exception as exc:  # a broken system or pool: the goal fails, the server lives on
            log.error(f"MinRad goal failed: {exc!r}")
            goal_handle.abort()
            return MinRad.Result(success=False, message=f"run failed: {exc}", log_path=run.log_path or "")
        msg = convert.minrad_result(result)
        msg.success, msg.message = end_goal(goal_handle, result.cancelled, "the bracket is partial")
        log.info(f"MinRad {run.experiment.name}: R* in [{result.radius:.4f}, {result.radius_upper:.4f}] "
                 f"after {result.simulations} simulations")
        return msg

    def request_stop(self):
        """Stop taking work and end what runs (called before the executor shuts down)."""
        self._stopping.set()

    def destroy_node(self):
        """Stop running goals (they return partial results), then close the pool."""
        self._stopping.set()
        wait_until_idle(lambda: self._active, 10.0)
        self._server.destroy()
        self.pool.close()
        return super().destroy_node()


def main(args=None):
    return run_node(MinRadServer, args=args, threads=16)


if __name__ == "__main__":
    raise SystemExit(main())
