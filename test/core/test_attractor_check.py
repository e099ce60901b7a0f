"""The attractor check before a run: a wrong attractor is reported everywhere, an unstable
equilibrium is refused (unless the user overrides it)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
import yaml

from robustness_ros.core.evaluation import SerialPool
from robustness_ros.core.logs.reader import open_log
from robustness_ros.core.minrad.attractor_check import AttractorError
from robustness_ros.core.minrad.run import MinRadRun
from robustness_ros.core.model.experiment import ExperimentError, load_experiment
from robustness_ros.core.optimize.evaluate import CandidateResult, score
from robustness_ros.core.optimize.run import optimize_experiment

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


# ---------------------------------------------------------------- the cloth held up by vibration (Kapitza)


def cloth_run(overrides):
    with SerialPool() as pool:
        return MinRadRun.from_request(load_experiment("cloth", overrides), samples=4, iterations=3,
                                      log_mode="off").execute(pool)


@pytest.mark.parametrize("drive", [0.0, 0.012])
def test_the_upright_cloth_without_its_stabilising_drive_is_refused(drive):
    """Undriven, the upright cloth is an equilibrium that any push topples; over-driven (12 mm)
    the upright cycle is unstable too (parametric flutter). Both are refused."""
    with pytest.raises(AttractorError, match=r"not an attractor"):
        cloth_run({"system.settings.drive_vertical": drive, "parameters": None})


def test_the_shipped_cloth_is_an_attractor_and_minrad_runs_on_it():
    result = cloth_run({})
    assert result.phase_simulations["attractor"] == 9 and not result.attractor_warnings
    assert 0 < result.radius <= result.radius_upper < 1.0 and result.certified
