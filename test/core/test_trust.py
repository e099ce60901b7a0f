"""What a goal's LoadPolicy lets a request load (robustness_ros/core/model/trust.py), checked on
real files: experiment files only inside the allowed directories (``..`` and symlinks out
refused, before the file is opened, its content never in the message), custom system types
refused before they are imported, resume only by run id of this user's plain directories, and
checkpoints that are data (a pickle beside one is never loaded; a replay that does not ask the
saved points is refused). The CLI and the Python API keep full trust."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from robustness_ros.core.evaluation import SerialPool
from robustness_ros.core.minrad.run import request_experiment
from robustness_ros.core.model.experiment import ExperimentError, load_experiment
from robustness_ros.core.model.options import RequestError
from robustness_ros.core.model.share import CONFIG_DIR
from robustness_ros.core.model.trust import FULL_TRUST, LoadPolicy, NotAllowed
from robustness_ros.core.optimize import checkpoint
from robustness_ros.core.optimize.run import Optimization, optimize_experiment

SECRET = "s3cr3t-token-of-the-outside-file"


@pytest.fixture
def dirs(tmp_path):
    allowed, outside = tmp_path / "allowed", tmp_path / "outside"
    allowed.mkdir()
    outside.mkdir()
    doc = yaml.safe_load((CONFIG_DIR / "analytic_ball.yaml").read_text())
    (allowed / "ball.yaml").write_text(yaml.safe_dump(doc))
    (outside / "ball.yaml").write_text(yaml.safe_dump({**doc, "description": SECRET}))
    broken = {**doc, "system": {**doc["system"], "dt": SECRET}}  # its error would quote the value
    (outside / "broken.yaml").write_text(yaml.safe_dump(broken))
    return allowed, outside, LoadPolicy.for_goals([allowed])


def marker_module(directory: Path, name: str, marker: Path) -> str:
    """A system module that creates ``marker`` when imported; its ``module:Class`` type."""
    (directory / f"{name}.py").write_text(f"from pathlib import Path\nPath({str(marker)!r}).touch()\n"
                                          "class Sys:\n    pass\n")
    return f"{name}:Sys"


def test_experiment_files_only_inside_the_allowed_directories(dirs, monkeypatch):
    allowed, outside, policy = dirs
    assert load_experiment(allowed / "ball.yaml", policy=policy).name == "analytic_ball"
    assert load_experiment("analytic_ball", policy=policy).name == "analytic_ball"  # names: the package's config/
    assert load_experiment(CONFIG_DIR / "pendulum.yaml", policy=policy).name == "pendulum"
    (allowed / "link.yaml").symlink_to(outside / "ball.yaml")
    (allowed / "sub").symlink_to(outside, target_is_directory=True)
    monkeypatch.chdir(allowed)
    for reference in (outside / "ball.yaml", allowed / ".." / "outside" / "ball.yaml", "../outside/ball.yaml",
                      allowed / "link.yaml", allowed / "sub" / "ball.yaml", outside / "broken.yaml",
                      outside / "missing.yaml", "bad\0name.yaml"):
        with pytest.raises(NotAllowed, match="not in a directory this node loads experiment files from") as info:
            load_experiment(reference, policy=policy)
        assert SECRET not in str(info.value)
    # the same files with full trust (the CLI): read, and a broken one's error shows its text
    assert load_experiment(outside / "ball.yaml").description == SECRET
    with pytest.raises(ExperimentError, match=SECRET):
        load_experiment(outside / "broken.yaml")
    # through a request: the refusal names the field
    with pytest.raises(RequestError, match="^experiment: .*not in a directory") as info:
        request_experiment(str(outside / "ball.yaml"), policy)
    assert info.value.field == "experiment"


def test_a_custom_system_type_is_refused_before_it_is_imported(dirs, tmp_path, monkeypatch):
    allowed, _, policy = dirs
    marker = tmp_path / "imported"
    monkeypatch.syspath_prepend(str(tmp_path))
    kind = marker_module(tmp_path, "marker_system_a", marker)
    doc = yaml.safe_load((allowed / "ball.yaml").read_text())
    doc["system"]["type"] = kind
    (allowed / "custom.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ExperimentError, match=r"system.type: 'marker_system_a:Sys': custom system types"):
        load_experiment(allowed / "custom.yaml", policy=policy)
    assert not marker.exists()
    allowing = LoadPolicy.for_goals([allowed], custom_systems=True)
    with pytest.raises(RequestError, match="has no class method"):  # imported (by its check): it is no system
        request_experiment(str(allowed / "custom.yaml"), allowing)
    assert marker.exists()
    # registered types and their import paths are not custom
    doc["system"]["type"] = "robustness_ros.core.systems.analytic:AnalyticEllipsoid"
    (allowed / "by_path.yaml").write_text(yaml.safe_dump(doc))
    assert load_experiment(allowed / "by_path.yaml", policy=policy).name == "analytic_ball"


@pytest.fixture
def run_of(tmp_path):
    """A finished 1-generation CMA-ES run of analytic_ball in runs/<id>; returns its directory."""
    with SerialPool() as pool:
        result = optimize_experiment("analytic_ball", pool, out=tmp_path / "runs" / "ball-run", method="cmaes",
                                     budget=8, popsize=4, samples=4, iterations=3, seed=1, log_mode="off",
                                     max_generations=1, report=False)
    return Path(result.run_dir)


def test_resume_by_run_id_only(run_of, tmp_path):
    policy, runs = LoadPolicy.for_goals([]), run_of.parent
    opt = Optimization.from_request(None, resume=run_of.name, parent=runs, policy=policy, max_generations=2)
    assert opt.run_dir == run_of.resolve() and opt.state.generations == 1
    (tmp_path / "elsewhere").mkdir()
    (runs / "link").symlink_to(run_of, target_is_directory=True)
    for resume in (str(run_of), "../runs/ball-run", "..", ".", "", "a/b", "link", "missing"):
        with pytest.raises(RequestError, match="^resume: ") as info:
            Optimization.from_request(None, resume=resume, parent=runs, policy=policy)
        assert info.value.field == "resume"
    # the CLI and the Python API: any directory
    assert Optimization.from_request(None, resume=str(run_of)).state.generations == 1


@pytest.mark.skipif(os.getuid() != 0, reason="giving a file to another user needs root")
def test_another_users_run_is_refused(run_of):
    policy = LoadPolicy.for_goals([])
    os.chown(run_of / checkpoint.CHECKPOINT, 4242, 4242)
    with pytest.raises(RequestError, match="checkpoint.json belongs to another user"):
        Optimization.from_request(None, resume=run_of.name, parent=run_of.parent, policy=policy)
    os.chown(run_of, 4242, 4242)
    with pytest.raises(RequestError, match="ball-run belongs to another user"):
        Optimization.from_request(None, resume=run_of.name, parent=run_of.parent, policy=policy)


def touch_payload(marker: Path) -> bytes:
    """A pickle that runs a shell command creating ``marker`` when loaded."""
    class Payload:
        def __reduce__(self):
            return os.system, (f"touch {marker}",)

    return pickle.dumps({"generations": 1, "search": Payload()})


def test_a_pickle_checkpoint_is_refused_and_never_loaded(run_of, tmp_path):
    marker = tmp_path / "pwned"
    payload = tmp_path / "payload.pkl"
    payload.write_bytes(touch_payload(marker))
    subprocess.run([sys.executable, "-c", "import pickle, sys; pickle.load(open(sys.argv[1], 'rb'))", payload],
                   check=True)
    assert marker.exists(), "the payload is not live"
    marker.unlink()
    doc = json.loads((run_of / checkpoint.CHECKPOINT).read_text())
    for search_file in ("search-00001.pkl", str(payload), "../../payload.pkl"):
        (run_of / "search-00001.pkl").write_bytes(payload.read_bytes())
        (run_of / checkpoint.CHECKPOINT).write_text(json.dumps({**doc, "format": 1, "search_file": search_file}))
        for policy in (FULL_TRUST, LoadPolicy.for_goals([])):
            with pytest.raises(checkpoint.CheckpointError, match="format 1 .* unpickling a file can run any code"):
                checkpoint.load(run_of, policy)
    assert not marker.exists()


def test_a_changed_checkpoint_is_refused(run_of, tmp_path):
    path = run_of / checkpoint.CHECKPOINT
    saved = path.read_text()
    doc = json.loads(saved)
    doc["candidates"][2]["x"][0] += 1e-9  # not the point the seed's search proposes
    path.write_text(json.dumps(doc))
    with pytest.raises(checkpoint.CheckpointError, match="generation 0's candidates are not the points"):
        checkpoint.load(run_of)
    # strings in pycma options (pycma evaluates them: this one would never end) and custom system
    # types: data only from a goal
    marker = tmp_path / "imported"
    doc = json.loads(saved)
    doc["settings"]["cma_options"] = {"popsize": "10**10**10"}
    path.write_text(json.dumps(doc))
    with pytest.raises(checkpoint.CheckpointError, match="cma_options: only numbers"):
        checkpoint.load(run_of, LoadPolicy.for_goals([]))
    doc["settings"]["cma_options"] = None
    doc["settings"]["experiment_raw"]["system"]["type"] = marker_module(tmp_path, "marker_system_b", marker)
    path.write_text(json.dumps(doc))
    sys.path.insert(0, str(tmp_path))
    try:
        with pytest.raises(checkpoint.CheckpointError, match="custom system types"):
            checkpoint.load(run_of, LoadPolicy.for_goals([]))
    finally:
        sys.path.remove(str(tmp_path))
    assert not marker.exists()
    # a symlinked checkpoint is not followed out of the run directory
    elsewhere = tmp_path / "elsewhere.json"
    path.rename(elsewhere)
    path.symlink_to(elsewhere)
    with pytest.raises(checkpoint.CheckpointError, match="is a symlink"):
        checkpoint.load(run_of, LoadPolicy.for_goals([]))
