"""Ray points simulated ahead of need on idle workers (core/minrad/lookahead.py): the run, its
records and its counts are those without looking ahead; only trials started grow."""

from __future__ import annotations

import numpy as np
import pytest

from robustness_ros import Dimension, DisturbanceSpace, MinRadSettings
from robustness_ros.core.evaluation import Evaluation, ProcessPool, SerialPool
from robustness_ros.core.minrad.context import RunContext
from robustness_ros.core.minrad.lookahead import AHEAD_ABOVE
from robustness_ros.core.minrad.rays import Ray
from robustness_ros.core.minrad.run import MinRadRun, run_experiment_minrad
from robustness_ros.core.minrad.session import Session
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.model.system import TrialResult

SPACE = DisturbanceSpace([Dimension("a", -2.0, 2.0), Dimension("b", -1.0, 1.0)])
R_STAR = 0.43


class FakePool:
    """Recovers inside |u| < R_STAR; every trial reports a wall time worth looking ahead for."""

    def __init__(self, idle: int):
        self.idle, self.calls = idle, 0

    def idle_workers(self) -> int:
        return self.idle

    def evaluate(self, factory, physical, *, parameters=None, record=False, on_result=None, should_stop=None,
                 stop_on_failure=True, on_extra=None) -> Evaluation:  # stops at the failure: nothing past it runs
        self.calls += 1
        out = Evaluation()
        for i, u in enumerate(SPACE.to_normalized(physical)):
            r = TrialResult(bool(np.linalg.norm(u) < R_STAR), wall_duration=2 * AHEAD_ABOVE)
            out.results.append(r)
            out.executed += 1
            if on_result is not None:
                on_result(i, r)
            if stop_on_failure and not r.recovered:
                break
        return out


def session_of(pool: FakePool, total: int = 1000, idle: bool = True, **sinks) -> Session:
    return Session(lambda physical, **kw: pool.evaluate(None, physical, **kw), SPACE, RunContext(**sinks),
                   total=total, max_radius=1.0, confidence=0.95, idle_workers=pool.idle_workers if idle else None)


def bisect(idle: int):
    pool, records = FakePool(idle), []
    session = session_of(pool, on_trial=records.append)
    session.run(np.zeros((1, 2)), True, "origin")  # measures the trial cost
    ray = Ray(np.array([0.6, 0.8]), 1e-3, 1.0, hi=1.0)
    session.run_rays([ray], "ray", None)
    return ray, [(r.trial_id, r.iteration, r.normalized.tolist(), r.result.recovered) for r in records], session, pool


@pytest.mark.parametrize("idle", [2, 3, 7])
def test_a_ray_bisected_with_points_run_ahead_is_the_same_ray_in_fewer_rounds(idle):
    ray, records, session, pool = bisect(1)
    ahead, ahead_records, ahead_session, ahead_pool = bisect(idle)
    assert (ahead.lo, ahead.hi, ahead.tests) == (ray.lo, ray.hi, ray.tests)
    assert ahead_records == records and ahead_session.simulations == session.simulations
    assert [h.phase for h in ahead_session.history] == [h.phase for h in session.history]
    assert ahead_pool.calls < pool.calls and ahead_session.executed > session.executed


def test_points_run_ahead_and_never_asked_for_are_reported_as_not_counted_at_the_end():
    """With on_extra, every trial the ray started is reported once: the asked-for ones counted
    (the same records as without looking ahead), the rest not counted at finish()."""
    _, plain_records, _, _ = bisect(1)
    pool, counted, extra = FakePool(3), [], []
    session = session_of(pool, on_trial=counted.append, on_extra=extra.append)
    session.run(np.zeros((1, 2)), True, "origin")
    session.run_rays([Ray(np.array([0.6, 0.8]), 1e-3, 1.0, hi=1.0)], "ray", None)
    session.finish()
    assert [(r.trial_id, r.iteration, r.normalized.tolist(), r.result.recovered) for r in counted] == plain_records
    assert extra and all(not r.counted for r in extra) and all(r.counted for r in counted)
    assert len(counted) + len(extra) == session.executed, "a trial that ran was not reported"
    ids = [r.trial_id for r in counted + extra]
    assert sorted(ids) == list(range(len(ids)))
    for r in extra:  # its outcome is the point's true one
        assert r.result.recovered == (np.linalg.norm(r.normalized) < R_STAR)


def test_nothing_runs_ahead_for_cheap_trials_or_without_idle_workers():
    pool = FakePool(4)
    session = session_of(pool, total=100)
    assert session.ahead.room(1) == 0  # no trial measured yet
    session.ahead.measure([TrialResult(True, wall_duration=AHEAD_ABOVE / 10)])
    assert session.ahead.room(1) == 0
    session.ahead.measure([TrialResult(True, wall_duration=100 * AHEAD_ABOVE)] * 3)
    assert session.ahead.room(1) == 3 and session.ahead.room(4) == 0
    assert session_of(pool, total=1, idle=False).ahead.room(1) == 0


def test_a_critical_run_looking_ahead_is_the_run_without():
    settings = MinRadSettings(samples=8, iterations=6, seed=2)
    plain = MinRadRun(SPACE, settings, None).execute(FakePool(1)).to_dict()
    ahead = MinRadRun(SPACE, settings, None).execute(FakePool(2)).to_dict()
    assert ahead.pop("simulations_total") > plain.pop("simulations_total")
    assert ahead == plain


def test_a_pybullet_like_run_on_two_workers_is_the_serial_run():
    """Trials of 6 ms (above AHEAD_ABOVE): points run ahead on the pool's idle worker."""
    exp = load_experiment("analytic_ball", {"system.settings.batch": False, "system.settings.sleep": 0.006,
                                            "minrad.samples": 8, "minrad.iterations": 6})
    with SerialPool() as serial:
        one = run_experiment_minrad(exp, serial).to_dict()
    with ProcessPool(2, local=True) as pool:
        two = run_experiment_minrad(exp, pool).to_dict()
    assert two.pop("simulations_total") >= one.pop("simulations_total")
    assert one == two


SLOW_BALL = {"system.settings.batch": False, "system.settings.sleep": 0.01, "minrad.samples": 8,
             "minrad.iterations": 6}  # 10 ms trials, one by one: worth running ray points ahead


def ahead_trials(log_path) -> int:
    """Trials of a log that ran ahead of need and were never asked for: not counted, in a ray
    batch (a ray's batches simulate every point, so nothing there runs past a deciding failure)."""
    from robustness_ros.core.logs import open_log

    with open_log(log_path) as log:
        return sum(1 for t in log.trials if not t.counted and t.phase in ("ray", "normal"))


def test_the_cli_with_two_workers_runs_ray_points_ahead(tmp_path):
    """`robustness minrad --workers 2` hands the pool's idle workers to the run (a regression:
    the CLI and the minrad server's run once never looked ahead)."""
    import json
    import subprocess
    import sys

    flags = [f for key, value in SLOW_BALL.items() for f in ("--set", f"{key}={value}")]
    out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", "analytic_ball", *flags, "--workers",
                          "2", "--log-mode", "trials", "--log-dir", str(tmp_path), "--json", "--quiet"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert ahead_trials(result["log_path"]) > 0
    with SerialPool() as serial:  # and the answer is the serial one
        one = run_experiment_minrad(load_experiment("analytic_ball", SLOW_BALL), serial).to_dict()
    for key in ("radius", "radius_upper", "simulations", "closest_failure", "history"):
        assert result[key] == one[key], key
