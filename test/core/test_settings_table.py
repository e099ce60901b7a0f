"""The settings table (core/model/minrad_settings.py) is the one place a minRad setting is
declared: the settings object, experiment files, the MinRad goal, the CLI and the docs all
follow it, and every default is resolved when the settings are built."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from robustness_ros.core.minrad.run import STRATEGY_TYPES
from robustness_ros.core.model.experiment import ExperimentError, load_experiment, parse_experiment
from robustness_ros.core.model.minrad_settings import SETTINGS, STRATEGIES, MinRadSettings, markdown
from robustness_ros.core.model.options import RequestError

ROOT = Path(__file__).resolve().parents[2]
PLACEHOLDER = {int: "-1", float: "-1.0", str: ""}
ACTION_TYPES = {int: ("int32", "int64"), float: ("float64",), str: ("string",)}


def action_goal_fields() -> dict[str, tuple[str, str, str]]:
    """name -> (type, placeholder, comment) of the MinRad goal's fields."""
    goal = (ROOT / "robustness_interfaces" / "action" / "MinRad.action").read_text().split("\n---\n")[0]
    out = {}
    for line in goal.splitlines():
        m = re.match(r"^(\w+(?:\[\])?)\s+(\w+)(?:\s+(\S+))?\s*(?:#\s*(.*))?$", line)
        if m:
            out[m.group(2)] = (m.group(1), m.group(3) or "", (m.group(4) or "").strip())
    return out


def test_the_settings_object_has_exactly_the_table_rows():
    assert [f.name for f in fields(MinRadSettings) if f.init] == list(SETTINGS)
    s = MinRadSettings()
    for row in SETTINGS.values():
        if row.derive is None:
            assert getattr(s, row.name) == row.default


def test_the_minrad_action_has_a_field_per_goal_setting_commented_with_its_doc():
    action = action_goal_fields()
    for row in SETTINGS.values():
        if not row.goal:
            assert row.name not in action
            continue
        kind, placeholder, comment = action[row.name]
        assert kind in ACTION_TYPES[row.kind], row.name
        assert placeholder == PLACEHOLDER[row.kind], f"{row.name}: its placeholder means 'not given'"
        assert comment in (row.doc, f"{row.doc} (default {row.default_words})"), \
            f"MinRad.action's comment of {row.name} is not the table's doc (and default)"
    settings_like = {name for name, (kind, _, _) in action.items() if kind in ("int32", "int64", "float64")}
    assert settings_like <= set(SETTINGS), "a numeric goal field that is no setting of the table"


def test_docs_show_the_table():
    assert markdown() in (ROOT / "docs" / "core.md").read_text(), \
        "docs/core.md's settings table is not core/model/minrad_settings.markdown()"


def test_cli_help_is_the_table():
    out = subprocess.run([sys.executable, "-m", "robustness_ros.cli", "minrad", "--help"], capture_output=True,
                         text=True, timeout=60, env=dict(os.environ, COLUMNS="1000"))
    assert out.returncode == 0, out.stderr
    text = " ".join(out.stdout.split())
    for row in SETTINGS.values():
        assert row.flag in text and " ".join(row.doc.split()) in text, row.name


def test_defaults_that_follow_other_settings_are_resolved_when_built_and_follow_them():
    s = MinRadSettings(samples=6, iterations=5)
    assert (s.refine_budget, s.verify_samples) == (30, 24)
    assert s.replace(samples=4).refine_budget == 20 and s.replace(samples=4).verify_samples == 16
    given = MinRadSettings(samples=6, refine_budget=7)
    assert given.replace(samples=4).refine_budget == 7 and given.replace(samples=4).verify_samples == 16
    with pytest.raises(RequestError, match="^refine_budget:"):
        MinRadSettings(refine_budget=0)
    with pytest.raises(TypeError, match="unknown minRad setting"):
        s.replace(sampels=3)


def test_an_experiment_file_is_checked_against_the_table_when_loaded():
    doc = load_experiment("analytic_ball").raw
    for key, value in (("strategy", "foo"), ("iterations", 41), ("samples", 0), ("confidence", 1.5),
                       ("verify_samples", -2)):
        bad = {**doc, "minrad": {**doc["minrad"], key: value}}
        with pytest.raises(ExperimentError, match=rf"^minrad\.{key}: "):
            parse_experiment(bad)
    with pytest.raises(ExperimentError, match=r"^minrad: unknown field\(s\) \['sampels'\]"):
        parse_experiment({**doc, "minrad": {"sampels": 3}})
    exp = parse_experiment({**doc, "minrad": {"samples": 6, "refine_budget": 9}, "log": {"mode": "trials"}})
    assert (exp.minrad.samples, exp.minrad.refine_budget, exp.minrad.verify_samples) == (6, 9, 24)
    assert exp.minrad.log_mode == "trials"
    assert MinRadSettings.for_experiment(exp, samples=5, strategy="").verify_samples == 20


def test_the_strategies_of_the_table_are_the_registry_and_own_their_settings():
    assert tuple(STRATEGY_TYPES) == STRATEGIES
    s = MinRadSettings(samples=6, iterations=5, refine_budget=11)
    for name, cls in STRATEGY_TYPES.items():
        strategy = cls.from_settings(s.replace(strategy=name))
        own = {f.name for f in fields(strategy)} - {"samples", "iterations", "max_radius", "seed", "confidence"}
        assert own == {row.name for row in SETTINGS.values() if row.strategy == name}, name
    assert STRATEGY_TYPES["critical"].from_settings(s).refine_budget == 11


def test_an_experiment_file_may_set_every_file_setting():
    doc = yaml.safe_load((ROOT / "config" / "analytic_ball.yaml").read_text())
    minrad = {row.file.split(".", 1)[1]: row.default for row in SETTINGS.values()
              if row.file.startswith("minrad.") and row.default is not None}
    assert parse_experiment({**doc, "minrad": minrad}).minrad == MinRadSettings(log_mode=doc["log"]["mode"])


def test_the_optimize_action_has_a_field_per_validation_setting_commented_with_its_doc():
    from robustness_ros.core.model.validation_settings import VALIDATION_SETTINGS

    goal = (ROOT / "robustness_interfaces" / "action" / "Optimize.action").read_text().split("\n---\n")[0]
    action = {}
    for line in goal.splitlines():
        m = re.match(r"^(\w+)\s+(\w+)\s+(\S+)\s*#\s*(.*)$", line)
        if m:
            action[m.group(2)] = (m.group(1), m.group(3), m.group(4).strip())
    for row in VALIDATION_SETTINGS.values():
        kind, placeholder, comment = action[row.name]
        assert (kind, placeholder) == ("int32", "-1"), row.name
        assert comment == f"{row.doc} (default {row.default_words})", row.name
