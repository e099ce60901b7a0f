"""minrad_server: the ``MinRad`` action over a shared pool of simulator worker processes, or
per goal over simulator nodes (backend ``ros``: spawned ``simulator_node`` processes or running
nodes named by ``simulators``; nodes/ros_backend.py, docs/simulator_contract.md).

A goal names an experiment and optional overrides; the core validates it (an invalid goal
ends ABORTED at once with a message naming the field), runs minRad through the pool and
logs the run. The server publishes feedback every finished trial (throttled) and every
iteration and honours cancel (returning the partial bracket). Several goals at once share
the one pool of ``workers`` processes. No algorithm lives here.

    ros2 run robustness_ros minrad_server --ros-args -p workers:=2
"""

from __future__ import annotations

from robustness_interfaces.action import MinRad

from ..core.evaluation.pools import BACKENDS, open_pool
from ..core.minrad.run import MinRadRun
from ..core.minrad.wording import result_lines
from ..core.model.minrad_settings import LOG_MODES, SETTINGS
from ..core.model.options import ExperimentError, RequestError
from .goal_limits import MINRAD_LIMITS, GoalLimits, declare_concurrent_goals, declare_load_policy
from .goal_server import RESULT_TIMEOUT, GoalServer
from .live_view import LiveView
from .minrad_messages import MinRadFeedback, MinRadRequest, absolute, minrad_result
from .parameters import Parameters, one_of, writable_directory
from .ros_backend import RosPool
from .runtime import run_node
from .simulators import ExternalSimulators, check_simulator_names, goal_simulators


class MinRadServer(GoalServer):
    """Serves ``minrad`` (robustness_interfaces/action/MinRad)."""

    def __init__(self):
        super().__init__("minrad_server")
        params = Parameters(self)
        self.workers = params.declare("workers", 2, "simulator worker processes shared by all goals",
                                      integer_range=(1, 256), read_only=True)
        self.backend = params.declare("backend", "process", "evaluation backend: process, serial, ray (a pool "
                                      "shared by all goals) or ros (each goal's trials go to simulator nodes)",
                                      read_only=True)
        self.simulators = params.declare_strings("simulators", "running simulator nodes (namespaces, e.g. /sim_a) "
                                                 "that goals with backend ros use ([] = spawn workers "
                                                 "simulator_node processes per goal)", read_only=True)
        self.simulator_timeout = params.declare("simulator_timeout", 120.0, "s a simulator gets to offer its "
                                                "evaluate service (spawned: start-up; running: discovery)",
                                                float_range=(1.0, 3600.0), read_only=True)
        self.ray_address = params.declare("ray_address", "", "Ray cluster to join with backend ray ('' = local)",
                                          read_only=True)
        params.declare("log_directory", "", "where MCAP logs of the goals that start from now on go "
                       "('' = the experiment's log.directory)", check=writable_directory,
                       apply=lambda v: setattr(self, "log_directory", v))
        params.declare("log_mode", SETTINGS["log_mode"].default, "log mode of the goals that give none, from now on: "
                       "off, trials, failures or all ('' = the experiment's log.mode)",
                       check=one_of(LOG_MODES, empty="the experiment's log.mode"),
                       apply=lambda v: setattr(self, "default_log_mode", v))
        self.trial_timeout = params.declare("trial_timeout", 0.0, "wall-clock seconds after which a hung trial is "
                                            "stopped and counted failed (0 = no limit)", float_range=(0.0, 86400.0),
                                            read_only=True)
        self.result_timeout = params.declare("result_timeout", RESULT_TIMEOUT, "s a finished goal's result stays "
                                             "available to clients (rclpy's default 900)",
                                             integer_range=(1, 86400), read_only=True)
        self.policy = declare_load_policy(params)
        self.limits = GoalLimits.declare(params, MINRAD_LIMITS)
        self.max_goals = declare_concurrent_goals(params, 16)
        if self.backend not in (*BACKENDS, "ros"):
            raise ValueError(f"parameter backend: {self.backend!r} is not one of {[*BACKENDS, 'ros']}")
        check_simulator_names(self.simulators, "parameter simulators")
        self.live = LiveView(self, params, lambda: self.pool)  # live/*: the running goal's trials (live_view.py)
        self.ros_pools: set = set()  # the pools of running ros-backend goals (closed with the server)
        self.pool = None if self.backend == "ros" else open_pool(
            self.backend, self.workers, address=self.ray_address or None, trial_timeout=self.trial_timeout or None)
        self.serve(MinRad, "minrad", result_timeout=self.result_timeout)
        self.get_logger().info(f"minrad action server ready ({self.backend} pool, {self.workers} workers)")

    def execute_goal(self, goal_handle):
        log = self.get_logger()
        try:
            request = MinRadRequest.of(goal_handle.request, log_mode=self.default_log_mode)
            run = MinRadRun.from_request(request.experiment, request.parameters, **request.settings,
                                         log_directory=self.log_directory or None, policy=self.policy,
                                         command=f"MinRad goal {bytes(goal_handle.goal_id.uuid).hex()}")
            self.limits.check_minrad(run.settings)
            simulators = goal_simulators(run.experiment, run.parameters, backend=request.backend,
                                         simulators=request.simulators, server_backend=self.backend,
                                         server_simulators=self.simulators, workers=self.workers,
                                         design_given=bool(request.parameters))
        except ExperimentError as exc:  # the experiment's file is the problem (it names the field)
            return self.reject(goal_handle, RequestError("experiment", str(exc)))
        except RequestError as exc:
            return self.reject(goal_handle, exc)
        s = run.settings
        log.info(f"MinRad goal: {run.experiment.name}, {s.samples} samples x {s.iterations} iterations, "
                 f"strategy {s.strategy}, seed {s.seed}")
        feedback = MinRadFeedback(s, goal_handle.publish_feedback)
        view = self.live.goal(run)
        try:
            pool = self.pool
            if simulators is not None:  # this goal's trials go to simulator nodes: a pool of its own
                log.info(f"{run.experiment.name}: trials go to "
                         + (f"simulators {simulators.names}" if isinstance(simulators, ExternalSimulators)
                            else f"{simulators.size} spawned simulator_node processes"))
                pool = RosPool(simulators, run.experiment.space.names, context=self.context,
                               parameters=run.parameters, trial_timeout=self.trial_timeout or None,
                               startup_timeout=self.simulator_timeout)
                self.ros_pools.add(pool)
            view.use(pool)
            try:
                result = run.execute(pool, feedback, view, should_stop=lambda: self.should_stop(goal_handle))
            finally:
                view.finish()
                if pool is not self.pool:  # the goal's simulators: spawned ones stop now
                    self.ros_pools.discard(pool)
                    pool.close()
        except Exception as exc:  # a broken system or pool: the goal fails, the server lives on
            return self.fail(goal_handle, "run failed", exc, log_path=absolute(run.log_path))
        msg = self.finish(goal_handle, minrad_result(result), result.cancelled, "the bracket is partial")
        log.info(f"MinRad {run.experiment.name} after {result.simulations} simulations: "
                 + "; ".join(result_lines(result, [d.unit for d in run.experiment.space.dimensions])))
        return msg

    def close(self) -> None:
        """Close the pools (worker processes, spawned simulators) once no goal uses them."""
        self.live.close()
        for pool in list(self.ros_pools):
            pool.close()
        if self.pool is not None:
            self.pool.close()


def main(args=None):
    return run_node(MinRadServer, args=args, threads=16)


if __name__ == "__main__":
    raise SystemExit(main())
