"""Held-out validation against ground truth: on the ellipsoid R*(shape) = min(shape, (2 - shape)/2)
(config/ellipsoid.yaml), the held-out R* of the best designs and of the default (shape 1.0,
R* = 0.5) lie within the estimator's resolution of the closed form; an under-sampled run's
in-run score exceeds its held-out value (winner's curse) and the output says so; the same
seed gives the same validation; a resumed run re-measures only designs new among its best."""

from __future__ import annotations

import pytest
import yaml

from robustness_ros.cli.optimize_commands import optimize_summary
from robustness_ros.core.logs import open_log
from robustness_ros.core.model.experiment import ExperimentError, load_experiment
from robustness_ros.core.model.options import RequestError
from robustness_ros.core.optimize.run import generation_seed, optimize_experiment
from robustness_ros.core.optimize.settings import resolve_optimize
from robustness_ros.core.optimize.validation import validation_seeds

from .test_optimize import run, true_radius


def test_held_out_radii_match_the_closed_form(pool, tmp_path):
    result = run(pool, tmp_path, method="cmaes", budget=12, samples=16, iterations=7, seed=1)
    v = result.validation
    assert v is not None and (len(v.seeds), v.samples, v.iterations) == (3, 32, 7)  # the table's defaults
    assert v.resolution == 2.0 ** -7
    assert [d.label for d in v.designs] == ["best", "2nd", "3rd", "default"]
    assert v.designs[0].candidate == result.best.index and v.designs[0].in_run == result.best_radius
    for d in v.designs:
        truth = true_radius(d.parameters["shape"])
        assert len(d.radius) == 3 and all(lo <= hi for lo, hi in zip(d.radius, d.radius_upper, strict=True))
        assert all(hi >= truth - 1e-9 for hi in d.radius_upper), "a failure below the true R* is impossible"
        assert d.lower.mean == pytest.approx(truth, abs=v.resolution), (d.label, d.radius, truth)
    default = v.designs[v.default]
    assert default.is_default and default.parameters == {"shape": 1.0} and default.in_run is None
    # the claimed improvement is the held-out one: paired per seed, against the closed form's
    recommended = v.designs[v.recommended]
    assert v.improvement.min <= v.improvement.mean <= v.improvement.max
    assert v.improvement.mean == pytest.approx(true_radius(recommended.parameters["shape"]) - 0.5,
                                               abs=2 * v.resolution)
    assert v.improvement.mean > 0.1
    assert (tmp_path / "run" / "validation.png").stat().st_size > 1000 and "validation" in result.plots
    text = optimize_summary(result)
    assert "held-out        3 fresh seeds x 32 samples" in text and "improvement     +" in text


def test_an_under_sampled_run_is_shown_optimistic(pool, tmp_path):
    """1 sample per sphere with the seed's bisection misses the failing caps: the best of 9
    such estimates overestimates (here shape 1.2, true R* 0.4, measured 1.0), the held-out
    runs (64 samples) do not."""
    experiment = load_experiment("ellipsoid", {"minrad.strategy": "bisection"})
    result = run(pool, tmp_path, experiment=experiment, method="grid", resolution=9, samples=1, iterations=6,
                 seed=0, validate_top=1, validate_samples=64)
    v = result.validation
    best = v.best
    truth = true_radius(best.parameters["shape"])
    assert best.in_run > truth + v.resolution, "the under-sampled in-run score should be optimistic here"
    assert best.optimistic and best.in_run > best.lower.max
    # the held-out brackets hold the truth (the seed's bisection tests R_max first: width 2h)
    assert all(lo <= truth <= hi <= lo + 2 * v.resolution for lo, hi in zip(best.radius, best.radius_upper, strict=True))
    assert f"winner's curse  best: in-run R* {best.in_run:.4g} exceeds every held-out lower end" \
        in optimize_summary(result)
    assert result.to_dict()["validation"]["designs"][0]["optimistic"] is True


def test_same_seed_same_validation_and_fresh_seeds(pool, tmp_path):
    fields = {"method": "grid", "resolution": 3, "samples": 4, "iterations": 4, "validate_seeds": 2}
    a = run(pool, tmp_path, "a", seed=7, **fields).validation.to_dict()
    b = run(pool, tmp_path, "b", seed=7, **fields).validation.to_dict()
    c = run(pool, tmp_path, "c", seed=8, **fields).validation
    assert a == b
    assert a["seeds"] == validation_seeds(7, 2) and c.seeds == validation_seeds(8, 2) != a["seeds"]
    assert not set(a["seeds"]) & {generation_seed(7, g) for g in range(100)}  # independent of the in-run seeds
    # the grid's middle node is the default (shape 1.0, the best of 0.2, 1.0, 1.8): measured once,
    # labelled both, and no improvement is claimed
    assert [d["label"] for d in a["designs"]] == ["best (default)", "2nd", "3rd"]
    assert a["recommended"] == a["default"] == 0 and a["improvement"] == {"mean": 0.0, "min": 0.0, "max": 0.0}


def test_a_resumed_run_re_measures_only_new_designs(pool, tmp_path):
    fields = {"method": "cmaes", "budget": 12, "samples": 6, "iterations": 5, "seed": 5, "validate_seeds": 2}
    full = run(pool, tmp_path, "full", **fields)
    cut = run(pool, tmp_path, "cut", max_generations=1, **fields)
    assert cut.validation is not None and len(cut.validation.designs) == 4
    first = {(tuple(d.x), s) for d in cut.validation.designs for s in cut.validation.seeds}
    resumed = optimize_experiment(None, pool, resume=tmp_path / "cut", max_generations=10, report=False)
    assert resumed.validation.to_dict() == full.validation.to_dict()
    import json
    held = json.loads((tmp_path / "cut" / "checkpoint.json").read_text())["held_out"]
    keys = [(tuple(r["x"]), r["seed"]) for r in held]
    assert len(keys) == len(set(keys)), "a design measured twice at one seed"
    needed = {(tuple(d.x), s) for d in full.validation.designs for s in full.validation.seeds}
    assert set(keys) == first | needed
    # the validation settings may change on resume: one more seed measures only that seed
    more = optimize_experiment(None, pool, resume=tmp_path / "cut", validate_seeds=3, report=False)
    assert len(more.validation.seeds) == 3 and more.validation.seeds[:2] == full.validation.seeds
    assert [d.radius[:2] for d in more.validation.designs] == [d.radius for d in full.validation.designs]


def test_held_out_runs_are_logged(pool, tmp_path):
    result = run(pool, tmp_path, method="grid", resolution=2, samples=4, iterations=3, seed=0, log_mode="trials",
                 validate_top=1, validate_seeds=2)
    (log_dir,) = (tmp_path / "run" / "held-out").iterdir()
    index = yaml.safe_load((log_dir / "index.yaml").read_text())
    entries = sorted(index["candidates"], key=lambda e: e["candidate"])
    v = result.validation
    assert len(entries) == 2 * len(v.designs) and {e["generation"] for e in entries} == {-1}
    measured = {(tuple(d.parameters.values()), s): r for d in v.designs for s, r in zip(v.seeds, d.radius, strict=True)}
    for e in entries:
        assert e["file"].startswith("held-out-")
        with open_log(log_dir / e["file"]) as log:
            assert log.result["seed"] == e["seed"] and log.result["radius_lower"] == e["radius"]
        assert measured[(tuple(e["parameters"].values()), e["seed"])] == e["radius"]


def test_validation_off_and_bad_settings_name_the_field(pool, tmp_path):
    assert run(pool, tmp_path, method="grid", resolution=2, samples=4, iterations=3, validate_top=0).validation is None
    for field, value in (("validate_top", -1), ("validate_seeds", 0), ("validate_samples", 0),
                         ("validate_iterations", 99)):
        with pytest.raises(RequestError) as info:
            resolve_optimize("ellipsoid", **{field: value})
        assert info.value.field == field
    with pytest.raises(ExperimentError, match="optimize.validate_seeds: must be a positive integer"):
        load_experiment("ellipsoid", {"optimize.validate_seeds": 0})
    s = resolve_optimize(load_experiment("ellipsoid", {"optimize.validate_top": 1}), samples=5)
    assert (s.validation.top, s.validation.seeds, s.validation.samples, s.validation.iterations) == (1, 3, 10, 10)


def other_ellipsoid(tmp_path):
    """The ellipsoid on other disturbance bounds (0.5, 4): R*(shape) = min(2 shape, (2 - shape)/4).
    With the first, min(R*) = min(shape, (2 - shape)/4): the first binds below shape 0.4, this one above."""
    doc = load_experiment("ellipsoid").raw
    doc["name"] = "ellipsoid_tall"
    doc["disturbances"] = [{"name": "x1", "kind": "initial_offset", "lower": -0.5, "upper": 0.5},
                           {"name": "x2", "kind": "initial_offset", "lower": -4.0, "upper": 4.0}]
    path = tmp_path / "ellipsoid_tall.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def test_several_experiments_score_their_minimum(pool, tmp_path):
    from robustness_ros.core.minrad.run import run_experiment_minrad

    tall = other_ellipsoid(tmp_path)
    result = run(pool, tmp_path, method="grid", resolution=5, samples=8, iterations=6, seed=2, also=[tall],
                 validate_top=1, validate_seeds=1)
    assert result.settings.also[0].name == "ellipsoid_tall"
    experiments = {e.name: e for e in result.settings.experiments}
    for c in result.candidates:  # the same seed measured separately, experiment by experiment
        alone = {name: run_experiment_minrad(e, pool, parameters=c.parameters,
                                             settings=result.settings.minrad.replace(seed=c.seed))
                 for name, e in experiments.items()}
        assert c.parts == {n: [r.radius, r.radius_upper] for n, r in alone.items()}
        assert c.radius == min(r.radius for r in alone.values())
        assert c.radius_upper == min(r.radius_upper for r in alone.values())
        assert c.simulations == sum(r.simulations for r in alone.values())
    shape = result.best_parameters["shape"]
    assert shape == pytest.approx(0.6) and result.best_radius == pytest.approx(min(0.6, 1.4 / 4), abs=2.0 ** -6)
    assert set(result.validation.best.parameters) == {"shape"} and result.validation.best.lower.mean > 0.3
    assert "score = min R* over ellipsoid, ellipsoid_tall" in optimize_summary(result)
    # the run resumes with both experiments
    resumed = optimize_experiment(None, pool, resume=tmp_path / "run", report=False)
    assert resumed.settings.also[0].raw == result.settings.also[0].raw and resumed.best == result.best


def test_several_experiments_need_one_parameter_space(tmp_path):
    with pytest.raises(RequestError, match="^experiments: pendulum's parameters .* differ from ellipsoid's"):
        resolve_optimize("ellipsoid", also=["pendulum"])
    with pytest.raises(RequestError, match="^experiments: names an experiment twice"):
        resolve_optimize("ellipsoid", also=["ellipsoid"])
