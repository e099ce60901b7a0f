"""``robustness optimize`` / ``robustness variance`` as a user runs them (subprocesses): the JSON
parses and holds the ground-truth answer, a cut run resumes, bad input exits 2 naming the field."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import yaml

from robustness_ros.core.model.experiment import load_experiment

ENV = dict(os.environ, MPLBACKEND="Agg")


def robustness(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "robustness_ros.cli", *map(str, args)], capture_output=True,
                          text=True, env=ENV, cwd=cwd, timeout=120)


def test_grid_json_finds_the_optimum_and_writes_the_report(tmp_path):
    out = tmp_path / "grid"
    p = robustness("optimize", "ellipsoid", "--method", "grid", "--resolution", "9", "--samples", "8",
                   "--iterations", "7", "--seed", "1", "--out", out, "--log-mode", "off", "--json")
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["method"] == "grid" and doc["evaluations"] == 9
    assert abs(doc["best"]["parameters"]["shape"] - 2 / 3) <= 0.2  # the grid spacing
    assert doc["best"]["radius"] <= doc["best"]["radius_upper"]
    assert json.loads((out / "result.json").read_text())["best"] == doc["best"]
    assert (out / "landscape.png").exists() and (out / "convergence.png").exists()


def test_cmaes_cut_and_resumed_equals_uninterrupted(tmp_path):
    common = ["optimize", "ellipsoid", "--method", "cmaes", "--budget", "12", "--samples", "6", "--iterations", "5",
              "--seed", "4", "--log-mode", "off", "--json", "--quiet"]
    full = robustness(*common, "--out", tmp_path / "full")
    cut = robustness(*common, "--out", tmp_path / "cut", "--generations", "1")
    assert full.returncode == 0 and cut.returncode == 0, full.stderr + cut.stderr
    assert json.loads(cut.stdout)["evaluations"] == 4
    resumed = robustness("optimize", "ellipsoid", "--resume", tmp_path / "cut", "--generations", "10", "--json")
    assert resumed.returncode == 0, resumed.stderr
    a, b = json.loads(full.stdout), json.loads(resumed.stdout)
    assert a["candidates"] == b["candidates"] and a["best"] == b["best"] and a["mean"] == b["mean"]


def test_text_summary(tmp_path):
    p = robustness("optimize", "ellipsoid", "--method", "cmaes", "--budget", "4", "--samples", "4",
                   "--iterations", "4", "--out", tmp_path / "r", "--log-mode", "off")
    assert p.returncode == 0, p.stderr
    assert "best            shape = " in p.stdout and "report" in p.stdout
    assert p.stderr == ""  # the progress bar only draws on a terminal (tqdm disable=None), never on stdout


def test_variance_json_and_plot(tmp_path):
    plot = tmp_path / "spread.png"
    p = robustness("variance", "ellipsoid", "--samples", "4,16", "--repeats", "3", "--iterations", "6",
                   "--plot", plot, "--json", "--quiet")
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert [r["samples"] for r in doc["rows"]] == [4, 16]
    for row in doc["rows"]:
        assert len(row["radii"]) == 3 and row["min"] <= row["median"] <= row["max"]
        assert row["min"] >= 0.5 - 2 ** -6  # the default design's R* = 0.5
    assert plot.stat().st_size > 1000
    text = robustness("variance", "ellipsoid", "--samples", "4", "--repeats", "2", "--iterations", "4", "--quiet")
    assert text.returncode == 0 and "IQR" in text.stdout


@pytest.mark.parametrize("args, field", [
    (["optimize", "no_such_experiment"], "experiment"),
    (["optimize", "ellipsoid", "--method", "simplex"], "method"),
    (["optimize", "ellipsoid", "--budget", "0"], "budget"),
    (["optimize", "ellipsoid", "--method", "grid", "--resolution", "3,3"], "resolution"),
    (["optimize", "ellipsoid", "--method", "grid", "--resolution", "x"], "--resolution"),
    (["optimize", "pendulum", "--method", "grid", "--resolution", "3,3,3"], "resolution"),
    (["optimize", "pendulum", "--method", "grid", "--resolution", "9"], "resolution"),  # 81 > budget 40
    (["optimize", "ellipsoid", "--sigma0", "1.5"], "sigma0"),
    (["optimize", "ellipsoid", "--samples", "0"], "samples"),
    (["optimize", "ellipsoid", "--param", "shape=9"], "shape"),
    (["optimize", "ellipsoid", "--resume", "/nonexistent/run"], "resume"),
    (["variance", "ellipsoid", "--samples", "4", "--repeats", "1"], "repeats"),
    (["variance", "ellipsoid", "--samples", "0,4"], "samples"),
])
def test_bad_field_exits_2_naming_it(tmp_path, args, field):
    p = robustness(*args, "--quiet", cwd=tmp_path)
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], p.stderr


def test_held_out_lines_and_several_experiments(tmp_path):
    """The text output gives the held-out R* beside the in-run one and the held-out improvement;
    two experiments on one P are scored by their minimum, each listed."""
    p = robustness("optimize", "ellipsoid", "pendulum", "--out", tmp_path / "bad", "--log-mode", "off")
    assert p.returncode == 2 and "experiments: pendulum's parameters" in p.stderr, p.stderr
    doc = load_experiment("ellipsoid").raw
    doc["name"] = "ellipsoid_wide"
    doc["disturbances"][0].update(lower=-2.0, upper=2.0)  # R*(shape) = min(shape / 2, (2 - shape) / 2)
    wide = tmp_path / "wide.yaml"
    wide.write_text(yaml.safe_dump(doc))
    p = robustness("optimize", "ellipsoid", wide, "--method", "grid", "--resolution", "5", "--samples", "8",
                   "--iterations", "5", "--validate-top", "1", "--validate-seeds", "2", "--out", tmp_path / "two",
                   "--log-mode", "off")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "score = min R* over ellipsoid, ellipsoid_wide" in out
    assert "\n  ellipsoid     R* " in out and "\n  ellipsoid_wide R* " in out
    assert "held-out        2 fresh seeds x 16 samples, 5 iterations" in out
    assert "\n  best (default) shape = 1: held-out " in out and "\n  default " not in out  # 1.0: best and default
    assert "improvement     none held out" in out
