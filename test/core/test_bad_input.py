"""Bad input, generated: random mutations of valid experiment documents, random request
fields, random bad CLI flags and broken MCAP files given to the log commands. Every case
is either accepted (and then works) or rejected with a clear error naming the field:
never another exception type, a traceback or a hang."""

from __future__ import annotations

import copy
import math
import subprocess
import sys

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robustness_ros.core.minrad.run import MinRadRun
from robustness_ros.core.model.experiment import ExperimentError, load_experiment, parse_experiment
from robustness_ros.core.model.minrad_settings import STRATEGIES
from robustness_ros.core.model.options import RequestError
from robustness_ros.core.systems import build_system, check_system

pytestmark = pytest.mark.timeout(120)
BASES = {name: load_experiment(name).raw for name in ("analytic_ball", "ellipsoid", "pendulum")}
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------------------
# experiment documents


def paths(node, prefix=()):
    """Every (path, value) in a document; list items by index."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from paths(v, (*prefix, i))


def dotted(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


junk = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.lists(st.integers(-3, 3), max_size=3), st.dictionaries(st.text(max_size=5),
                                                                                     st.integers(), max_size=2),
)


@st.composite
def mutated(draw):
    name = draw(st.sampled_from(sorted(BASES)))
    doc = copy.deepcopy(BASES[name])
    candidates = [p for p, _ in paths(doc) if p]
    path = draw(st.sampled_from(candidates))
    parent = doc
    for p in path[:-1]:
        parent = parent[p]
    kind = draw(st.sampled_from(["replace", "delete", "unknown", "nan"]))
    if kind == "delete" and isinstance(parent, dict):
        del parent[path[-1]]
    elif kind == "unknown" and isinstance(parent[path[-1]], dict):
        parent[path[-1]][draw(st.sampled_from(["colour", "bogus_field", "Samples"]))] = 1
    elif kind == "nan":
        parent[path[-1]] = math.nan
    else:
        parent[path[-1]] = draw(junk)
    return name, doc, path


def names_the_field(message: str, path) -> bool:
    """The error names the mutated field, one of its enclosing sections, or (for a value
    other fields are checked against, e.g. system.dt) the field it conflicts with."""
    top = path[0]
    return top in message or dotted(path) in message or "experiment" in message


@FAST
@given(mutated())
def test_a_mutated_experiment_is_valid_or_an_error_naming_the_field(case):
    name, doc, path = case
    try:
        exp = parse_experiment(doc, source=f"{name}.yaml")
        check_system(exp)  # what its system reads, as every run checks it before simulating
    except ExperimentError as exc:
        assert names_the_field(str(exc), path), f"{dotted(path)} mutated, error says: {exc}"
        return
    if exp.system.type == "analytic_ellipsoid":  # instant to build: the builder must validate too
        try:
            system = build_system(exp)
        except ExperimentError as exc:
            assert "system" in str(exc)
            return
        assert system.space.dim == exp.space.dim


VALID_YAML = yaml.safe_dump(BASES["analytic_ball"], sort_keys=False).encode()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_a_garbage_or_truncated_yaml_file_is_an_experiment_error(tmp_path, data):
    path = tmp_path / "broken.yaml"
    for content in (data, VALID_YAML[: len(data) * 7 % len(VALID_YAML)]):
        path.write_bytes(content)
        try:
            load_experiment(path)
        except ExperimentError as exc:
            assert str(exc)
        except UnicodeDecodeError:
            pytest.fail("undecodable bytes escaped as UnicodeDecodeError")


# ---------------------------------------------------------------------------
# request (goal / CLI) fields


request_values = {
    "samples": st.integers(-10**6, 10) | junk,
    "iterations": st.integers(-10**6, 60) | junk,
    "max_radius": st.floats(allow_nan=True, allow_infinity=True) | junk,
    "strategy": st.sampled_from([*STRATEGIES, "", "magic"]) | junk,
    "seed": st.integers(-10**12, 10**12) | junk,
    "log_mode": st.sampled_from(["off", "trials", "", "sometimes"]) | junk,
}


@FAST
@given(st.fixed_dictionaries({}, optional=request_values),
       st.dictionaries(st.sampled_from(["scale", "mass", ""]), st.floats(allow_nan=True) | junk, max_size=2))
def test_random_request_fields_are_valid_or_a_request_error_naming_one(fields, parameters):
    try:
        s = MinRadRun.from_request("analytic_ball", parameters, **fields).settings
    except RequestError as exc:
        assert exc.field in (*request_values, "parameters")
        assert str(exc).startswith(f"{exc.field}: ")
        return
    except TypeError as exc:  # a non-mapping can not be parameters
        pytest.fail(f"TypeError escaped: {exc}")
    assert s.samples >= 1 and 1 <= s.iterations <= 40 and s.max_radius > 0 and math.isfinite(s.max_radius)
    assert s.strategy in STRATEGIES and s.seed >= 0 and s.log_mode in ("off", "trials", "failures", "all")


# ---------------------------------------------------------------------------
# the command line


FLAG_WORDS = {
    "--samples": "samples", "--iterations": "iterations", "--max-radius": "max", "--seed": "seed",
    "--strategy": "strategy", "--workers": "workers", "--set": "", "--param": "", "--backend": "backend",
    "--log-mode": "log", "--ray-address": "ray",
}
flag_values = st.one_of(st.integers(-10**6, 0).map(str), st.sampled_from(["x", "", "1.5", "nan", "-inf", "1e400",
                                                                          "=", "scale=", "a=b", "minrad.samples=0",
                                                                          "scale=1e9", "mass=1", "--"]),
                        st.text(st.characters(codec="ascii", exclude_characters="\x00"), max_size=6))


def run_cli(argv, capsys):
    from robustness_ros.cli.main import main

    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    return code, capsys.readouterr().err


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(sorted(FLAG_WORDS)), flag_values), min_size=1, max_size=2))
def test_random_bad_flags_exit_2_with_one_line_naming_the_problem(capsys, flags):
    argv = ["minrad", "analytic_ball", "--quiet", "--log-mode", "off", "--iterations", "3", "--samples", "4"]
    for flag, value in flags:
        argv += [flag, value]
    code, err = run_cli(argv, capsys)
    assert "Traceback" not in err
    if code == 0:
        return  # the flags happened to be valid; the run finished
    assert code in (1, 2), err
    last = err.strip().splitlines()[-1]
    assert last.startswith("robustness minrad: error: ") or last.startswith("robustness: error: "), err
    assert len(last) < 400
    words = [FLAG_WORDS[f] for f, _ in flags]
    assert any(w in last for w in words) or any(v and v in last for _, v in flags) or "key=value" in last \
        or "experiment" in last or "parameter" in last, last


def test_the_real_entry_point_reports_bad_flags_in_one_line():
    for args, word in ((["--samples", "0"], "samples"), (["--max-radius", "nan"], "max_radius"),
                       (["--seed", "-3"], "seed"), (["--workers", "-1"], "workers"),
                       (["--ray-address", "auto"], "--ray-address"),
                       (["--backend", "ray", "--ray-address", "127.0.0.1:9"], "127.0.0.1:9")):
        out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", "analytic_ball", "--quiet", *args],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2, (args, out.stderr)
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and word in lines[0] and "Traceback" not in out.stderr, out.stderr


# ---------------------------------------------------------------------------
# broken MCAP logs


@pytest.fixture(scope="module")
def good_log(tmp_path_factory):
    from ..logs.synth import make_trials, write_run

    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    write_run(path, make_trials(4, steps=40), mode="all")
    return path


def broken_logs(good_log, directory):
    data = good_log.read_bytes()
    cases = {"empty.mcap": b"", "text.mcap": b"not an mcap file\n" * 5, "zeros.mcap": bytes(4096),
             "magic_only.mcap": data[:8], "header_only.mcap": data[:64]}
    for frac in (0.1, 0.35, 0.6, 0.9, 0.99):
        cases[f"cut{int(frac * 100)}.mcap"] = data[: int(len(data) * frac)]
    flipped = bytearray(data)
    for i in range(100, len(flipped), 97):
        flipped[i] ^= 0xFF
    cases["flipped.mcap"] = bytes(flipped)
    out = []
    for name, content in cases.items():
        p = directory / name
        p.write_bytes(content)
        out.append(p)
    out.append(directory / "missing.mcap")
    (directory / "a_directory.mcap").mkdir()
    out.append(directory / "a_directory.mcap")
    return out


@pytest.mark.parametrize("command", [["inspect", "--trials"], ["plot", "--trial", "0"]])
def test_log_commands_on_broken_files_give_one_clear_line(good_log, tmp_path, capsys, command):
    for path in broken_logs(good_log, tmp_path):
        argv = [command[0], str(path), *command[1:]]
        if command[0] == "plot":
            argv += ["--out", str(tmp_path / "p.png")]
        code, err = run_cli(argv, capsys)
        assert "Traceback" not in err, (path.name, err)
        if code == 0:  # a torn tail after complete chunks is still readable
            assert path.name.startswith(("cut", "flipped")), path.name
            continue
        assert code == 2, (path.name, code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"robustness {command[0]}: error: "), (path.name, err)
        assert path.name in lines[0] or "recover" in lines[0], (path.name, lines[0])


def test_replay_on_broken_files_exits_2_before_ros_starts(good_log, tmp_path):
    for path in broken_logs(good_log, tmp_path)[:6] + [tmp_path / "missing.mcap"]:
        out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "replay", str(path)], capture_output=True,
                             text=True, timeout=60)
        assert "Traceback" not in out.stderr, out.stderr
        assert out.returncode == 2, (path.name, out.returncode, out.stderr)
        assert len(out.stderr.strip().splitlines()) == 1 and path.name in out.stderr


def test_yaml_dump_of_the_bases_round_trips():  # the generators start from valid documents
    for name, doc in BASES.items():
        assert parse_experiment(yaml.safe_load(yaml.safe_dump(doc))).name == name
