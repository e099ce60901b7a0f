"""The `robustness` command, run as a subprocess on the instant analytic experiment."""

import json
import subprocess
import sys

import pytest
import yaml

from robustness_ros.core.model.experiment import load_experiment

R_STAR = 0.4  # config/analytic_ball.yaml: normalised semi-axes (0.4, 0.6)


def robustness(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "robustness_ros.cli", *args], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


def test_experiments_lists_names_and_descriptions():
    out = robustness("experiments")
    assert out.returncode == 0, out.stderr
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("analytic_ball"))
    assert "closed-form" in line


@pytest.mark.parametrize("command", [["experiments"], ["experiments", "--json"]])
def test_a_closed_pipe_ends_the_command_without_a_traceback(command):
    """`robustness experiments | head -1`: the reader is gone before the output is written."""
    import os

    read_end, write_end = os.pipe()
    os.close(read_end)  # every write now fails with EPIPE
    try:
        out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", *command], stdout=write_end,
                             stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert out.returncode == 141 and out.stderr == "", out.stderr


def test_minrad_json_brackets_the_known_radius():
    out = robustness("minrad", "analytic_ball", "--samples", "8", "--iterations", "7", "--seed", "4",
                     "--strategy", "adaptive", "--json")
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["radius"] <= R_STAR <= res["radius_upper"]
    assert (res["samples"], res["iterations"], res["seed"], res["strategy"]) == (8, 7, 4, "adaptive")
    assert len(res["history"]) == 7 and res["dimension_names"] == ["push_x", "push_y"]


def test_param_and_set_reach_the_system_and_the_summary_is_readable():
    out = robustness("minrad", "analytic_ball", "--param", "scale=1.5", "--set", "minrad.samples=8", "--workers", "2")
    assert out.returncode == 0, out.stderr
    hi = float(out.stdout.split("R* <= ")[1].split(",")[0])
    lo = float(out.stdout.split("samples at |u| = ")[1].split(":")[0])
    # R*(scale) = scale * R*: certified above it, the statistical lower end within a resolution step of it
    assert lo - 2.0 ** -8 <= 1.5 * R_STAR <= hi <= 1.5 * R_STAR + 0.01
    assert "simulations" in out.stdout and "certified: push_x = " in out.stdout


def test_grid_plot_and_json(tmp_path):
    png = tmp_path / "map.png"
    out = robustness("grid", "analytic_ball", "--resolution", "9", "--plot", str(png), "--json", "--quiet")
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    grid = res["grid"]
    assert len(grid["recovered"]) == 9 and grid["simulations"] == 81
    assert grid["closest_failure_norm"] >= R_STAR
    assert res["minrad"]["radius"] <= R_STAR
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, words", [
    (["minrad", "analytic_ball", "--set", "minrad.samples=0"], ["minrad.samples"]),
    (["minrad", "analytic_ball", "--param", "scale=9"], ["scale", "bounds"]),
    (["minrad", "analytic_ball", "--param", "mass=1"], ["unknown parameter", "mass"]),
    (["minrad", "analytic_ball", "--strategy", "magic"], ["strategy", "magic"]),
    (["minrad", "analytic_ball", "--set", "disturbances.push_x.lower=5"], ["disturbances[0]", "lower"]),
    (["minrad", "no_such_experiment"], ["unknown experiment", "no_such_experiment"]),
    (["minrad", "analytic_ball", "--samples", "many"], ["--samples", "many"]),
])
def test_bad_input_exits_2_naming_the_field(args, words):
    out = robustness(*args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    for w in words:
        assert w in out.stderr


def test_grid_needs_two_dimensions(tmp_path):
    doc = load_experiment("analytic_ball").raw
    doc["disturbances"].append({"name": "push_z", "lower": -1.0, "upper": 1.0})
    doc["system"]["settings"]["semi_axes"] = [80.0, 60.0, 1.0]
    path = tmp_path / "three.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = robustness("grid", str(path), "--resolution", "5")
    assert out.returncode == 2 and "disturbances" in out.stderr and "3" in out.stderr


def test_json_stdout_stays_clean_when_a_simulator_prints_from_c():
    pytest.importorskip("pybullet")  # pybullet prints "argv[0]=" to file descriptor 1 on connect
    from robustness_ros.core.model.experiment import available_experiments
    if "bullet_pendulum" not in available_experiments():
        pytest.skip("no bullet_pendulum experiment")
    out = robustness("minrad", "bullet_pendulum", "--samples", "3", "--iterations", "2", "--json", "--quiet",
                     "--workers", "2")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["experiment"] == "bullet_pendulum"
