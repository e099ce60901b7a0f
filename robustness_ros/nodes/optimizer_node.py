"""optimizer_node: the ``Optimize`` action, each candidate's robustness a ``MinRad`` goal.

A goal names an experiment and optional settings and limits (budget, generations, wall
time), or ``resume``: the run directory of an interrupted optimisation to continue. The
core validates it (an invalid goal ends ABORTED at once, the message naming the field) and
runs the optimiser (:class:`~robustness_ros.core.optimize.run.Optimization`) with an
evaluator that sends a generation's candidates as MinRad goals to the minrad server all at
once (common random numbers: the generation's seed in every goal; ``backend: ros`` has
the server spawn simulator nodes with each candidate's design) and waits for their results;
the held-out validation at the end is MinRad goals too. Feedback after every generation; cancel cancels the outstanding MinRad goals and
returns the best so far; the report (result.json, plots, checkpoints) goes to
``output_directory``. No algorithm lives here.

    ros2 run robustness_ros minrad_server --ros-args -p workers:=2
    ros2 run robustness_ros optimizer_node
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from robustness_interfaces.action import MinRad, Optimize

from ..core.minrad.wording import brief
from ..core.model.minrad_settings import LOG_MODES, SETTINGS, MinRadSettings
from ..core.model.options import RequestError
from ..core.optimize.evaluate import Candidate, CandidateResult
from ..core.optimize.run import DEFAULT_RUNS_DIR, Optimization
from . import optimize_messages as messages
from .goal_limits import OPTIMIZE_LIMITS, GoalLimits, declare_concurrent_goals, declare_load_policy
from .goal_server import GoalServer
from .goals import GoalClient, ResultRetry, ServerWatch, expired
from .parameters import Parameters, one_of, writable_directory
from .runtime import run_node

POLL = 0.05  # s, how often a waiting evaluation checks for cancel


class MinRadGoalEvaluator:
    """Evaluates a generation by sending one MinRad goal per candidate (all in flight at
    once: each is sent as soon as the previous one was accepted) and waiting on their result
    futures with a threading event (never spinning: the node's executor spins in other
    threads)."""

    def __init__(self, client: GoalClient, experiment: str, settings: MinRadSettings, log_mode: str = "off",
                 cancel_timeout: float = 15.0, server_timeout: float = 30.0, backend: str = ""):
        self.client = client
        self.backend = backend
        self.experiment = experiment
        self.settings = settings
        self.log_mode = log_mode
        self.cancel_timeout = cancel_timeout
        self.server_timeout = server_timeout

    def held_out(self, settings: MinRadSettings, _log=None) -> MinRadGoalEvaluator:
        """This evaluator sending goals with other minRad settings (the held-out validation's;
        the minrad server logs them as it logs every goal)."""
        return MinRadGoalEvaluator(self.client, self.experiment, settings, self.log_mode, self.cancel_timeout,
                                   self.server_timeout, self.backend)

    def __call__(self, candidates: list[Candidate], should_stop) -> list[CandidateResult]:
        n = len(candidates)
        handles: list = [None] * n
        responses: list = [None] * n
        errors: list[str] = []
        lock = threading.Lock()
        changed = threading.Event()

        server = ServerWatch(self.client, self.server_timeout)
        gone = f"the minrad server was unavailable for {self.server_timeout:g} s"

        def on_result(i, future):
            with lock:
                if responses[i] is None:
                    responses[i] = future.result()
            changed.set()

        for i, c in enumerate(candidates):
            goal = messages.candidate_goal(c, self.experiment, self.settings, self.log_mode, self.backend)
            # a lost acceptance is adopted, a busy server waited for (goals.py)
            handle = self.client.send(goal, should_stop=lambda: should_stop() or server.gone())
            if handle is None:  # stopped, or the server went, before it took the goal
                if server.gone():
                    errors.append(f"candidate {c.index}: {gone}")
                break
            with lock:
                handles[i] = handle
            if not handle.accepted:
                errors.append(f"candidate {c.index}: the minrad server rejected the goal")
                break
            handle.get_result_async().add_done_callback(lambda f, i=i: on_result(i, f))

        cancelled = False
        overdue = ResultRetry(self.client)
        while True:
            with lock:
                done = sum(r is not None for r in responses) + len(errors)
                waiting = [(i, h) for i, h in enumerate(handles) if h is not None and responses[i] is None]
            if done >= n:
                break
            for i, h in waiting:  # a lost result answer is asked for again
                overdue.poll(h, lambda f, i=i: on_result(i, f))
            if errors:
                break
            if server.gone():
                errors.append(gone)
                break
            if should_stop():
                cancelled = True
                break
            changed.wait(POLL)
            changed.clear()
        if cancelled or errors:
            self._cancel_outstanding(handles, responses, lock)
        if errors:
            raise RuntimeError(errors[0])
        return [self._candidate_result(c, response, cancelled)
                for c, response in zip(candidates, responses, strict=True)]

    @staticmethod
    def _candidate_result(c: Candidate, response, cancelled: bool) -> CandidateResult:
        if response is None:  # cancelled before it answered
            return CandidateResult(0.0, 0.0, 0.0, 0, cancelled=True)
        if expired(response):
            raise RuntimeError(f"MinRad goal for candidate {c.index}: its result expired at the server "
                               "before it was fetched (raise the server's result_timeout)")
        r = response.result
        if not r.success and not r.cancelled:
            if r.message.startswith("goal rejected"):  # a request error: the optimisation is wrong
                raise RuntimeError(f"MinRad goal for candidate {c.index}: {r.message}")
            return CandidateResult.failed(f"candidate {c.index}: {r.message}", r.log_path)
        return messages.candidate_result(r, cancelled)

    def _cancel_outstanding(self, handles, responses, lock) -> None:
        """Cancel every accepted goal without a result and wait (bounded) until they end."""
        with lock:
            pending = [(i, h) for i, h in enumerate(handles) if h is not None and h.accepted and responses[i] is None]
        for _, h in pending:
            h.cancel_goal_async()
        deadline = time.monotonic() + self.cancel_timeout
        while time.monotonic() < deadline:
            with lock:
                if all(responses[i] is not None for i, _ in pending):
                    return
            time.sleep(POLL)


class OptimizerNode(GoalServer):
    """Serves ``optimize`` (robustness_interfaces/action/Optimize) over the ``minrad`` action."""

    idle_timeout = 20.0  # cancelling a generation's MinRad goals takes up to the evaluator's cancel_timeout

    def __init__(self):
        super().__init__("optimizer_node")
        params = Parameters(self)
        self.minrad_action = params.declare("minrad_action", "minrad", "MinRad action the candidates are sent to",
                                            read_only=True)
        params.declare("output_directory", DEFAULT_RUNS_DIR, "parent of the run directories (report, plots, "
                       "checkpoints) of the goals that start from now on", check=writable_directory,
                       apply=lambda v: setattr(self, "output_directory", v))
        params.declare("log_mode", SETTINGS["log_mode"].default, "log_mode of the candidates' MinRad goals of the goals that start from "
                       "now on: off, trials, failures or all ('' = the experiment's log.mode)",
                       check=one_of(LOG_MODES, empty="the experiment's log.mode"),
                       apply=lambda v: setattr(self, "log_mode", v))
        params.declare("server_timeout", 30.0, "s to wait for the minrad server (goals that start from now on)",
                       float_range=(0.0, 3600.0), apply=lambda v: setattr(self, "server_timeout", float(v)))
        self.policy = declare_load_policy(params)
        self.limits = GoalLimits.declare(params, OPTIMIZE_LIMITS)
        self.max_goals = declare_concurrent_goals(params, 4)
        self._run_dirs: set[str] = set()  # run directories of the goals in progress
        self._run_dirs_lock = threading.Lock()
        self._client = GoalClient(self, MinRad, self.minrad_action, callback_group=self.callback_group)
        self.serve(Optimize, "optimize")
        self.get_logger().info(f"optimize action server ready (candidates via '{self.minrad_action}')")

    def execute_goal(self, goal_handle):
        goal = goal_handle.request
        try:
            backend = messages.optimize_backend(goal)
            request = messages.optimize_request(goal)
            opt = Optimization.from_request(request.pop("experiment"), parent=self.output_directory,
                                            command=f"Optimize goal {bytes(goal_handle.goal_id.uuid).hex()}",
                                            policy=self.policy, admit=self.limits.check_optimize, **request)
            if opt.settings.also:  # the candidates' MinRad goals carry one experiment
                raise RequestError("resume", "a run scored over several experiments is resumed from the command "
                                             "line (robustness optimize --resume), not over ROS")
            experiment = messages.experiment_reference(opt.settings.experiment,
                                                       "resume" if goal.resume else "experiment", self.policy)
            run_dir = self._claim(opt.run_dir)
        except RequestError as exc:
            return self.reject(goal_handle, exc)
        try:
            return self._optimize(goal_handle, opt, experiment, backend, resuming=bool(goal.resume))
        finally:
            with self._run_dirs_lock:
                self._run_dirs.discard(run_dir)

    def _optimize(self, goal_handle, opt: Optimization, experiment: str, backend: str, resuming: bool):
        log = self.get_logger()
        server_timeout, log_mode = self.server_timeout, self.log_mode  # this goal's, whatever is set meanwhile
        if not self._client.wait_for_server(timeout_sec=server_timeout):
            goal_handle.abort()
            return Optimize.Result(success=False, message=f"no MinRad server on '{self.minrad_action}' within "
                                                          f"{server_timeout:g} s")
        settings = opt.settings
        names = settings.experiment.parameters.names
        log.info(f"Optimize goal: {settings.experiment.name} by {settings.method}, budget {settings.budget}, "
                 f"seed {settings.seed}, {'resuming ' if resuming else ''}run directory {opt.run_dir}"
                 + (f", candidates on the {backend} backend" if backend else ""))

        def on_generation(record):
            goal_handle.publish_feedback(messages.optimize_feedback(record, settings.budget, names))

        evaluator = MinRadGoalEvaluator(self._client, experiment, settings.minrad, log_mode,
                                        server_timeout=server_timeout, backend=backend)
        try:
            result = opt.run(evaluator, on_generation=on_generation,
                             should_stop=lambda: self.should_stop(goal_handle))
        except Exception as exc:  # a failing candidate goal or report: this goal fails, the node lives on
            return self.fail(goal_handle, "optimisation failed", exc, report_path=messages.absolute(opt.run_dir))
        msg = self.finish(goal_handle, messages.optimize_result(result), result.cancelled,
                          "the result is the best so far")
        log.info(f"Optimize {settings.experiment.name}: best {brief(msg.best_radius_lower, msg.best_radius_upper)} "
                 f"after {result.evaluations} evaluations ({msg.message})")
        if result.validation is not None:
            v = result.validation
            log.info(f"held out ({len(v.seeds)} seeds x {v.samples} samples): best R* {v.best.lower.mean:.4g} "
                     f"[{v.best.lower.min:.4g}, {v.best.lower.max:.4g}] (in-run {v.best.in_run:.4g}); improvement of "
                     f"{v.designs[v.recommended].label} over the default {v.improvement.mean:+.4g} "
                     f"[{v.improvement.min:+.4g}, {v.improvement.max:+.4g}]")
        return msg

    def _claim(self, run_dir) -> str:
        """One goal per run directory: a second goal resuming a run in progress is refused."""
        key = str(Path(run_dir).resolve())
        with self._run_dirs_lock:
            if key in self._run_dirs:
                raise RequestError("resume", f"{run_dir} is being run by another goal")
            self._run_dirs.add(key)
        return key

    def close(self) -> None:
        """Destroy the MinRad client once no goal uses it."""
        self._client.destroy()


def main(args=None):
    return run_node(OptimizerNode, args=args, threads=8)


if __name__ == "__main__":
    raise SystemExit(main())
