"""The attractor check before a run: a wrong attractor is reported everywhere, an unstable
equilibrium is refused (unless the user overrides it)."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import pytest
import yaml

from robustness_ros.core.evaluation import SerialPool
from robustness_ros.core.logs.reader import open_log
from robustness_ros.core.minrad.attractor_check import RECOVERY_NOTE, AttractorError
from robustness_ros.core.minrad.run import MinRadRun
from robustness_ros.core.model.experiment import ExperimentError, load_experiment, parse_experiment
from robustness_ros.core.model.options import RequestError
from robustness_ros.core.optimize.evaluate import CandidateResult, score
from robustness_ros.core.optimize.run import optimize_experiment
from robustness_ros.core.optimize.settings import resolve_optimize

# the pendulum balanced upright: an equilibrium (zero disturbance stays), not an attractor
UPRIGHT = {"system.settings.initial_angle": math.pi, "attractor.expected": None, "failure.max_angle": 20.0}
WRONG = {"attractor.expected": [0.5, 0.0]}  # hanging is found, but 0.5 rad is expected


def run(overrides, **fields):
    fields.setdefault("log_mode", "off")
    with SerialPool() as pool:
        return MinRadRun.from_request(load_experiment("pendulum", overrides), samples=4, iterations=3,
                                      **fields).execute(pool)


def test_an_unstable_equilibrium_is_refused_and_the_log_keeps_the_evidence(tmp_path):
    with pytest.raises(AttractorError, match=r"not an attractor \(unstable equilibrium or saddle\).*stability_check"):
        run(UPRIGHT, log_mode="trials", log_directory=str(tmp_path))
    (log_file,) = tmp_path.glob("*.mcap")
    with open_log(log_file) as log:
        phases = [t.phase for t in log.trials]
        assert phases[0] == "origin" and phases[1:] == ["attractor"] * 8
        assert log.trials[0].recovered and not all(t.recovered for t in log.trials[1:])
        assert any("not an attractor" in w for w in log.run_info.warnings)


def test_the_check_can_be_overridden_and_the_hanging_pendulum_passes_it():
    forced = run({**UPRIGHT, "attractor.stability_check": False})
    assert forced.phase_simulations.get("attractor") == 1  # the origin only
    hanging = run({})
    assert hanging.phase_simulations["attractor"] == 9 and not hanging.attractor_warnings


def test_a_wrong_attractor_is_in_the_result_json_and_the_log(tmp_path):
    result = run(WRONG, log_mode="trials", log_directory=str(tmp_path))
    (warning,) = result.attractor_warnings
    assert "not the expected one" in warning and warning in result.warnings
    with open_log(result.log_path) as log:
        assert warning in log.run_info.warnings and log.result["attractor_warnings"] == [warning]
    doc = load_experiment("pendulum").raw
    doc["attractor"]["expected"] = [0.5, 0.0]
    path = tmp_path / "wrong.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", str(path), "--samples", "4",
                          "--iterations", "2", "--json", "--quiet", "--log-mode", "off"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert any("not the expected one" in w for w in json.loads(out.stdout)["attractor_warnings"])


def test_a_candidate_on_another_attractor_is_invalid_and_scored_zero(tmp_path):
    ok = CandidateResult(0.5, 0.51, 0.004, 40)
    assert score(ok, 4, 3) == 0.5
    assert score(CandidateResult(0.5, 0.51, 0.004, 40, invalid="attractor found is not the expected one"), 4, 3) == 0
    with SerialPool() as pool:
        result = optimize_experiment(load_experiment("pendulum", WRONG), pool, out=tmp_path / "opt", method="grid",
                                     resolution=2, samples=4, iterations=2, log_mode="off")
    measured = [c for c in result.candidates if not c.error]  # a design that never settles is an error instead
    assert len(measured) >= 3 and all(c.invalid and c.score == 0 and c.radius > 0 for c in measured), [
        (c.parameters, c.invalid, c.score, c.radius, c.error) for c in result.candidates]
    for c in measured:  # each design's own settling is reported, not another design's
        assert f"damping={c.parameters['damping']:.4g}, length={c.parameters['length']:.4g}" in c.invalid


def test_a_design_that_cannot_settle_leaves_no_trace_on_the_next_one():
    """Candidates share a worker's system; one that never settles (damping 0.5, length 2 within
    60 s) must not leave its physics behind: re-applying the design before it gives that
    design's outcomes and warnings again (the optimiser test above caught a candidate with
    another design's warning when its goals interleaved with the failing one's)."""
    import numpy as np

    from robustness_ros.core.evaluation.trials import SystemCache
    from robustness_ros.core.systems import build_system

    experiment = load_experiment("pendulum", WRONG)
    cache, key = SystemCache(), "pendulum"
    good, bad = {"damping": 3.0, "length": 2.0}, {"damping": 0.5, "length": 2.0}
    disturbances = np.random.default_rng(0).uniform([-3.0, -10.0], [3.0, 10.0], (200, 2))

    def measure():
        system = cache.get(key, lambda: build_system(experiment), good)
        return [(r.recovered, r.reason) for r in system.run_batch(disturbances)], list(system.warnings)

    before = measure()
    with pytest.raises(ExperimentError, match="no fixed point"):
        cache.get(key, None, bad)
    assert measure() == before
    assert "damping=3, length=2" in before[1][0]


def test_a_designs_probes_run_on_that_design_whatever_its_worker_ran_before():
    """A worker's probes share its system with the ordinary trials: after trials of design B,
    the probes of design A (which the worker probed before, so its cache thought it still held
    A) must run on A again, as on a fresh pool. They ran on B (the cloth's held-out numbers
    changed between identical runs: a default refused on a fresh pool passed after another
    design's trials, and the check's count of simulations moved its radius)."""
    import numpy as np

    from robustness_ros.core.evaluation import ExperimentSystemFactory
    from robustness_ros.core.evaluation.factories import ProbeFactory

    experiment = load_experiment("pendulum")
    base = ExperimentSystemFactory.from_experiment(experiment)
    probe = ProbeFactory(base, (2.0, 4.0, 6.0, 8.0))
    a, b = experiment.design(None), experiment.design({"damping": 2.0, "length": 1.5})
    kick = np.array([[0.05, 0.0], [0.0, 0.2]])

    def peaks(pool, factory, design):
        return [r.info["peaks"] for r in pool.evaluate(factory, kick, parameters=design).results]

    with SerialPool() as pool:
        fresh = peaks(pool, probe, a)
    with SerialPool() as pool:
        assert peaks(pool, probe, b) != fresh  # the designs' probes tell them apart
        first = peaks(pool, probe, a)
        pool.evaluate(base, kick, parameters=b)  # the shared system now holds B
        again = peaks(pool, probe, a)
    assert first == again == fresh


# ---------------------------------------------------------------- the cloth held up by vibration (Kapitza)


def cloth_check(drive: float):
    """The attractor check of the cloth at ``drive`` (m), given as an explicit setting of the
    design parameter (measured as given, outside P's bounds too)."""
    run = MinRadRun.from_request(load_experiment("cloth", {"system.settings.drive_vertical": drive}), log_mode="off")
    assert run.parameters["drive_vertical"] == drive
    with SerialPool() as pool:
        return run.attractor_check(pool)


def cloth_truth(drive: float, seconds: float = 30.0) -> tuple[float, float]:
    """Independently of the check: a 1e-3 out-of-plane push simulated for ``seconds`` with no
    recovery rule; (when the top row fell below the bar, or inf; the largest distance to the
    settled cycle over the last 5 s)."""
    import numpy as np

    from robustness_ros.core.systems import build_system

    system = build_system(load_experiment("cloth", {"system.settings.drive_vertical": drive, "parameters": None,
                                                    "attractor.expected": None}))
    y0 = system.start_state[None, :].copy()
    system.apply_disturbance(y0, np.array([[1e-3, 0.0]]))
    states = system.kernels.integrate(y0[0], system.p, system.start_time, system.dt, int(seconds / system.dt))
    top = [system.state_names.index(f"z_3_{c}") for c in range(4)]
    fell = np.flatnonzero(states[:, top].min(axis=1) < 0.0)
    ref = system.attractor.states
    late = states[-int(5.0 / system.dt):, system.tracked_index]
    phase = (np.arange(len(states)) % len(ref))[-len(late):]
    return (fell[0] * system.dt if fell.size else np.inf), float(np.sqrt(((late - ref[phase]) ** 2).mean(axis=1)).max())


@pytest.mark.parametrize("drive", [0.0, 0.006, 0.011])
def test_the_upright_cloth_is_refused_where_it_falls_or_flutters(drive):
    """Undriven or under-driven (<= 6 mm) the upright cloth falls, slowly near 6 mm (a push of
    1e-3 still looks recovered after one window there); over-driven (11 mm) it flutters. The
    check refuses all three, naming what it found."""
    fell, late = cloth_truth(drive)
    assert fell < 30.0 or late > 10 * 0.002, (fell, late)        # the truth: it falls, or flutters beyond eps
    check = cloth_check(drive)
    assert check.method == "contraction" and not check.stable
    assert "not an attractor" in check.problem() and ("flipped" in check.problem() or "beyond attractor.eps" in check.problem())


@pytest.mark.parametrize("drive", [0.007, 0.010])
def test_the_upright_cloth_is_accepted_where_the_drive_holds_it(drive):
    """7-10 mm: a push settles onto a neighbouring cycle within eps and stays there."""
    fell, late = cloth_truth(drive)
    assert fell == float("inf") and late < 0.002, (fell, late)
    check = cloth_check(drive)
    assert check.stable and check.method == "contraction", check.problem()
    assert any("drive_vertical = 0.007" in w and "measured as given" in w for w in check.warnings) == (drive < 0.008)


def test_the_shipped_cloth_is_an_attractor_and_minrad_runs_on_it():
    result = cloth_run({})
    assert result.phase_simulations["attractor"] == 9 and not result.attractor_warnings
    assert 0 < result.radius <= result.radius_upper < 1.0 and result.certified


def cloth_run(overrides):
    with SerialPool() as pool:
        return MinRadRun.from_request(load_experiment("cloth", overrides), samples=4, iterations=3,
                                      log_mode="off").execute(pool)


def test_an_explicit_setting_of_a_design_parameter_is_measured_and_a_conflict_is_refused():
    """``--set system.settings.drive_vertical=0.002`` is the run's design value (measured as
    given, with a warning: outside P's bounds) and refused by the check; a design value that
    contradicts it, or an optimisation that would vary it, is one error naming both."""
    with pytest.raises(AttractorError, match="cloth: the settled state is not an attractor"):
        cloth_run({"system.settings.drive_vertical": 0.002})
    experiment = load_experiment("cloth", {"system.settings.drive_vertical": 0.002})
    (warning,) = experiment.design_warnings
    assert "system.settings.drive_vertical = 0.002" in warning and "[0.008, 0.01]: measured as given" in warning
    with pytest.raises(RequestError, match=r"^parameters: drive_vertical = 0.009 conflicts with "
                                           r"system.settings.drive_vertical = 0.002 .*parameters.drive_vertical"):
        MinRadRun.from_request(experiment, {"drive_vertical": 0.009})
    with pytest.raises(RequestError, match=r"^experiment: system.settings.drive_vertical = 0.002 .*"
                                           r"parameters.drive_vertical\) would be varied by an optimisation"):
        resolve_optimize(experiment)
    # a setting that mirrors the default is no explicit value, and follows a changed default
    moved = load_experiment("cloth", {"parameters.drive_vertical.default": 0.0085})
    assert moved.explicit == {} and moved.design()["drive_vertical"] == 0.0085
    assert resolve_optimize(moved).experiment.name == "cloth"
    given = load_experiment("cloth", {"system.settings.drive_vertical": 0.009, "parameters.drive_vertical.default": 0.0085})
    assert given.explicit == {"drive_vertical": 0.009}
    with pytest.raises(ExperimentError, match=r"system.settings.drag: expected a number \(it is design parameter"):
        load_experiment("cloth", {"system.settings.drag": "much"})


# ---------------------------------------------------------------- a slow instability (test/ode_toys.py: Spiral)


def spiral(growth: float, system: str = "Spiral", **settings):
    return parse_experiment({
        "name": "spiral",
        "system": {"type": f"test.ode_toys:{system}", "dt": 0.01, "t_max": 20.0, "settings": {"growth": growth, **settings}},
        "attractor": {"eps": 0.01, "window": 1.0, "settle_time": 5.0},
        "disturbances": [{"name": "x", "kind": "offset_x", "lower": -1.0, "upper": 1.0},
                         {"name": "v", "kind": "offset_v", "lower": -1.0, "upper": 1.0}],
        "minrad": {"samples": 4, "iterations": 2},
    })


def spiral_check(growth: float, system: str = "Spiral", **settings):
    with SerialPool() as pool:
        return MinRadRun.from_request(spiral(growth, system, **settings), log_mode="off").attractor_check(pool)


def test_a_slowly_unstable_fixed_point_is_refused_with_its_growth_rate():
    """x'' = 2 s x' - x grows as exp(s t) (the linearisation's eigenvalues s +- i sqrt(1 - s^2)):
    at s = 0.05 a 1e-3 push stays within eps = 0.01 for the whole 40 s horizon, so only its
    growth shows it; the check reports the rate found, within 10 % of s."""
    check = spiral_check(0.05)
    assert check.method == "contraction" and not check.stable
    late = max(p.info["peaks"][-1] for p in check.probes)
    assert late < 0.01   # the probes never left eps: "recovered within eps" could not see it
    match = re.search(r"growth factor ([0-9.]+) over 20 s \(([0-9.]+) / s\)", check.problem())
    assert match and abs(float(match.group(2)) - 0.05) < 0.005, check.problem()
    with pytest.raises(AttractorError, match="growth factor"):
        with SerialPool() as pool:
            MinRadRun.from_request(spiral(0.05), log_mode="off").execute(pool)


def test_a_stable_spiral_is_accepted_and_a_system_without_probes_gets_the_recovery_check():
    assert spiral_check(-0.05).stable and spiral_check(0.0).stable   # decaying; neutral (bounded)
    fallback = spiral_check(0.05, "SpiralWithoutProbe")
    assert fallback.method == "recovery" and fallback.stable   # what the earlier check said
    assert fallback.notes == [RECOVERY_NOTE] and spiral_check(0.05).notes == []


def test_a_creep_every_trajectory_shares_is_not_growth_and_an_instability_under_it_still_is():
    """CreepingSpiral: z creeps at 1e-4 / s whatever is done (as a settled A1 on pybullet pitches
    at 4e-6 rad / s: docs/core.md). The stable spiral's probes then rise 1.2e-3 -> 2.3e-3 over
    20 s, which read alone is growth (x 2 > 1.1: the rule before refused it); the undisturbed run
    rises just as much, and the probes' excess over it does not grow: accepted. The unstable
    spiral under the same creep still grows past it, and a settled state that itself drifts away
    exponentially (z' = 1e-4 + 0.03 z) is no creep to discount: both refused."""
    from robustness_ros.core.minrad.attractor_check import probe_verdict

    stable = spiral_check(-0.05, "CreepingSpiral")
    assert stable.stable and stable.method == "contraction", stable.problem()
    assert stable.drift is not None and stable.simulations == 10 and stable.records[-1].radius == 0.0
    alone = [probe_verdict(p, 0.01)[0] for p in stable.probes]    # the probes judged without the drift
    assert all("grew from" in why for why in alone), alone
    unstable = spiral_check(0.05, "CreepingSpiral")
    assert not unstable.stable and "beyond the undisturbed run's own grew" in unstable.problem()
    assert max(p.info["peaks"][-1] for p in unstable.probes) < 0.01   # within eps: only its growth shows it
    drifting = spiral_check(-0.05, "CreepingSpiral", drift_rate=0.03)
    assert not drifting.stable and "distance grew from" in drifting.problem()
