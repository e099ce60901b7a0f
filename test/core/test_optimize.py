"""Design optimisation against ground truth: on the ellipsoid R*(shape) = min(shape, (2 - shape)/2)
peaks at shape = 2/3 with R* = 2/3 (config/ellipsoid.yaml). Grid and CMA-ES both find it,
results repeat for a seed, an interrupted run resumes to the same answer, flat fitness
does not end a run early, bad input names the field."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from robustness_ros.core.evaluation import SerialPool
from robustness_ros.core.logs import open_log
from robustness_ros.core.model.experiment import load_experiment
from robustness_ros.core.model.options import RequestError
from robustness_ros.core.optimize.run import Optimization, generation_seed, optimize_experiment
from robustness_ros.core.optimize.settings import resolve_optimize
from robustness_ros.core.optimize.variance import radius_spread

OPTIMUM = 2 / 3


def true_radius(shape: float) -> float:
    return min(shape, (2 - shape) / 2)


def run(pool, tmp_path, name="run", experiment="ellipsoid", **fields):
    fields.setdefault("log_mode", "off")
    return optimize_experiment(experiment, pool, out=tmp_path / name, **fields)


def seed_bisection(name: str = "ellipsoid"):
    """The experiment estimated with the seed's bisection (its R* is quantised to the resolution)."""
    return load_experiment(name, {"minrad.strategy": "bisection"})


def test_grid_finds_the_optimum_within_its_resolution(pool, tmp_path):
    result = run(pool, tmp_path, method="grid", resolution=9, samples=16, iterations=8, seed=2)
    h = 2.0 ** -8
    spacing = 1.6 / 8
    shape = result.best_parameters["shape"]
    assert abs(shape - OPTIMUM) <= spacing
    nodes = np.linspace(0.2, 1.8, 9)
    assert result.best_radius == pytest.approx(max(true_radius(s) for s in nodes), abs=2 * h)
    # every node's bracket against the closed form
    assert result.landscape["axes"][0] == pytest.approx(list(nodes))
    for s, lo, hi in zip(nodes, result.landscape["radius"], result.landscape["radius_upper"], strict=True):
        assert hi >= true_radius(s) - 1e-9, "a failing sample below the true R* is impossible"
        assert lo == pytest.approx(true_radius(s), abs=0.03)
    assert result.evaluations == 9 and result.stop_reasons == ["grid complete"] and result.mean is None
    doc = json.loads((tmp_path / "run" / "result.json").read_text())
    assert doc["best"]["parameters"]["shape"] == shape
    assert {"convergence", "landscape"} <= set(result.plots)
    assert all((tmp_path / "run" / f"{k}.png").stat().st_size > 1000 for k in ("convergence", "landscape"))


def test_cmaes_finds_the_optimum(pool, tmp_path):
    result = run(pool, tmp_path, method="cmaes", budget=40, samples=16, iterations=8, seed=1)
    h = 2.0 ** -8
    shape = result.best_parameters["shape"]
    assert abs(shape - OPTIMUM) < 0.05
    assert abs(result.mean_parameters["shape"] - OPTIMUM) < 0.05
    assert result.best_radius - h <= true_radius(shape) <= result.best_radius_upper
    assert result.best_radius >= OPTIMUM - 0.05
    assert result.evaluations == 40 and result.generations == 10  # pycma's 1-D popsize 4
    assert [g.seed for g in result.history] == [generation_seed(1, g) for g in range(10)]
    # common random numbers: every candidate of a generation used the generation's seed
    for c in result.candidates:
        assert c.seed == generation_seed(1, c.generation)
    best = [g.best_radius for g in result.history]
    assert best == sorted(best) and best[-1] == result.best_radius


def test_same_seed_same_result_and_resume_after_interruption(pool, tmp_path):
    fields = {"method": "cmaes", "budget": 16, "samples": 6, "iterations": 5}
    full = run(pool, tmp_path, "full", seed=5, **fields)
    again = run(pool, tmp_path, "again", seed=5, **fields)
    other = run(pool, tmp_path, "other", seed=6, **fields)
    assert again.candidates == full.candidates and again.mean == full.mean
    assert [c.x for c in other.candidates] != [c.x for c in full.candidates]

    # cut by a generation limit after 2 generations, then resumed with the same budget
    cut = run(pool, tmp_path, "cut", seed=5, max_generations=2, **fields)
    assert cut.generations == 2 and cut.stop_reasons == ["max_generations (2)"]
    resumed = optimize_experiment(None, pool, resume=tmp_path / "cut", max_generations=100, report=False)
    assert resumed.candidates == full.candidates
    assert resumed.best == full.best and resumed.mean == full.mean
    assert resumed.validation == full.validation and full.validation is not None

    # cancelled in the middle of generation 3 (the partial generation is discarded), resumed
    generations = []
    calls = {"n": 0}

    def should_stop():
        if len(generations) >= 3:
            calls["n"] += 1
            return calls["n"] > 5  # a few checks into generation 3's minRad runs
        return False

    stopped = run(pool, tmp_path, "stopped", seed=5, on_generation=generations.append, should_stop=should_stop,
                  **fields)
    assert stopped.cancelled and stopped.generations == 3 and stopped.evaluations == 12
    assert stopped.validation is None  # a cancelled run is not validated (resuming does it)
    assert stopped.candidates == full.candidates[:12]
    resumed = optimize_experiment(None, pool, resume=tmp_path / "stopped", report=False)
    assert resumed.candidates == full.candidates and resumed.mean == full.mean
    assert resumed.validation == full.validation


def test_grid_resumes_too(pool, tmp_path):
    fields = {"method": "grid", "resolution": 7, "popsize": 3, "samples": 8, "iterations": 5, "seed": 3}
    full = run(pool, tmp_path, "full", **fields)
    cut = run(pool, tmp_path, "cut", max_generations=1, **fields)
    assert cut.evaluations == 3
    with pytest.raises(RequestError, match="out: .* already holds"):
        run(pool, tmp_path, "cut", **fields)
    resumed = optimize_experiment(None, pool, resume=tmp_path / "cut", max_generations=10)
    assert resumed.candidates == full.candidates and resumed.landscape == full.landscape


def test_flat_fitness_does_not_end_the_run(pool, tmp_path):
    # 3 iterations: R* is measured in steps of 1/8, every design with 0.5 <= R* < 0.75 scores 0.5
    fields = {"method": "cmaes", "budget": 40, "samples": 16, "iterations": 3, "seed": 0}
    pycma_default = run(pool, tmp_path, "default", seed_bisection(), cma_options={"tolflatfitness": 1}, **fields)
    assert "cma tolflatfitness" in pycma_default.stop_reasons
    assert pycma_default.evaluations < 40
    ours = run(pool, tmp_path, "ours", seed_bisection(), **fields)
    assert ours.evaluations == 40 and not any("flat" in r for r in ours.stop_reasons)
    assert ours.best_radius == 0.5  # the best the 1/8 resolution can tell


def test_per_candidate_logs(pool, tmp_path):
    result = run(pool, tmp_path, method="grid", resolution=3, samples=4, iterations=3, seed=0, log_mode="trials")
    (log_dir,) = [p for p in (tmp_path / "run").iterdir() if p.is_dir() and p.name != "held-out"]
    index = yaml.safe_load((log_dir / "index.yaml").read_text())
    entries = sorted(index["candidates"], key=lambda e: e["candidate"])  # listed as their threads started
    assert [e["candidate"] for e in entries] == [0, 1, 2]
    for entry, cand in zip(entries, result.candidates, strict=True):
        assert entry["radius"] == cand.radius and entry["seed"] == cand.seed
        assert (log_dir / entry["file"]).stat().st_size > 0
        assert cand.log_path.endswith(entry["file"])
        with open_log(log_dir / entry["file"]) as log:  # a complete run log: it ends with the run's summary
            assert log.result["radius_lower"] == cand.radius and log.result["seed"] == cand.seed
            assert log.result["radius_upper"] == cand.radius_upper


def test_two_dimensional_path_plot(tmp_path):
    with SerialPool() as pool:
        result = optimize_experiment("pendulum", pool, out=tmp_path / "p", method="cmaes", budget=6, samples=4,
                                     iterations=3, seed=0, log_mode="off")
    assert result.generations == 1 and set(result.best_parameters) == {"damping", "length"}
    assert (tmp_path / "p" / "path.png").stat().st_size > 1000


@pytest.mark.parametrize("fields, field", [
    ({"experiment": "no_such_experiment"}, "experiment"),
    ({"method": "simplex"}, "method"),
    ({"budget": 0}, "budget"),
    ({"method": "cmaes", "budget": 3}, "budget"),
    ({"method": "grid", "resolution": 0}, "resolution"),
    ({"method": "grid", "resolution": [3, 3]}, "resolution"),
    ({"method": "grid", "resolution": 50}, "resolution"),
    ({"sigma0": 0.0}, "sigma0"),
    ({"popsize": 1}, "popsize"),
    ({"samples": 0}, "samples"),
    ({"iterations": -2}, "iterations"),
    ({"seed": -1}, "seed"),
    ({"max_time": -5.0}, "max_time"),
    ({"log_mode": "sometimes"}, "log_mode"),
])
def test_bad_input_names_the_field(fields, field):
    fields = dict(fields)
    experiment = fields.pop("experiment", "ellipsoid")
    with pytest.raises(RequestError) as info:
        resolve_optimize(experiment, **fields)
    assert info.value.field == field
    assert str(info.value).startswith(f"{field}: ")


def test_resume_of_a_directory_without_a_run_is_named(tmp_path):
    with pytest.raises(RequestError, match="resume: .*no checkpoint.json"):
        Optimization.resume(tmp_path)


def test_variance_narrows_with_more_samples(pool):
    study = radius_spread(seed_bisection(), pool, [4, 32], 6, iterations=8, seed=0)  # shape 1.0: R* = 0.5
    few, many = study.rows
    assert study.seeds == list(range(6)) and len(few.radii) == 6
    assert all(r >= 0.5 - 2.0 ** -8 for r in few.radii + many.radii)
    assert abs(many.mean - 0.5) < abs(few.mean - 0.5)  # few samples miss the failing caps: too high
    assert many.std < few.std and many.max - many.min <= few.max - few.min
    assert many.mean_simulations > few.mean_simulations
    with pytest.raises(RequestError, match="repeats"):
        radius_spread("ellipsoid", pool, [4], 1)


def test_report_and_checkpoint_keep_their_keys(pool, tmp_path):
    """result.json and checkpoint.json are read by people and by resumed runs: their keys stay."""
    run(pool, tmp_path, method="grid", resolution=2, samples=4, iterations=3, seed=0)
    report = json.loads((tmp_path / "run" / "result.json").read_text())
    saved = json.loads((tmp_path / "run" / "checkpoint.json").read_text())
    assert set(report) == {"experiment", "method", "parameter_names", "best", "mean", "evaluations", "generations",
                           "simulations", "history", "candidates", "stop_reasons", "cancelled", "elapsed",
                           "settings", "run_dir", "report_path", "plots", "landscape", "warnings", "validation"}
    assert set(saved) == {"format", "settings", "generations", "evaluations", "simulations", "elapsed",
                          "candidates", "history", "held_out"}
    settings = {"method", "budget", "resolution", "sigma0", "popsize", "samples", "iterations", "seed",
                "max_generations", "max_time", "log_mode", "tie_break", "cma_options", "experiment",
                "experiment_source", "also", "validate_top", "validate_seeds", "validate_samples",
                "validate_iterations"}
    assert set(report["settings"]) == settings and set(saved["settings"]) == settings | {"experiment_raw"}
    assert (report["settings"]["samples"], report["settings"]["iterations"]) == (4, 3)
    candidate = {"index", "generation", "x", "parameters", "seed", "radius", "radius_upper", "resolution",
                 "simulations", "cancelled", "log_path", "warnings", "error", "invalid", "parts", "score"}
    assert all(set(c) == candidate for c in report["candidates"] + saved["candidates"])
    assert report["best"] == max(report["candidates"], key=lambda c: (c["score"], -c["index"]))
    generation = {"generation", "evaluations", "seed", "sigma", "mean_x", "mean_parameters",
                  "generation_best_radius", "generation_mean_radius", "best_radius", "best_radius_upper",
                  "best_parameters", "best_index", "simulations", "elapsed"}
    assert all(set(h) == generation for h in report["history"] + saved["history"])
    assert set(report["validation"]) == {"seeds", "samples", "iterations", "resolution", "designs", "recommended",
                                         "default", "improvement", "improvement_upper", "simulations"}
    assert all(set(d) == {"label", "x", "parameters", "is_default", "candidate", "in_run", "in_run_upper", "radius",
                          "radius_upper", "simulations", "lower", "upper", "log_paths", "errors", "optimistic"}
               for d in report["validation"]["designs"])
    assert all(set(r) == {"x", "parameters", "seed", "samples", "iterations", "radius", "radius_upper", "simulations",
                          "log_path", "error", "invalid", "parts"} for r in saved["held_out"])
