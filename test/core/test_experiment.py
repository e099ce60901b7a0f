"""Experiment YAML: loading, dotted overrides, and errors that name the field."""

import pytest
import yaml

from robustness_ros.core.model.experiment import ExperimentError, apply_overrides, load_experiment, parse_experiment

BASE = {
    "name": "t",
    "system": {"type": "analytic_ellipsoid", "dt": 0.01, "t_max": 1.0, "settings": {"semi_axes": [1.0, 1.0]}},
    "disturbances": [{"name": "a", "lower": -2.0, "upper": 2.0}, {"name": "b", "lower": 0.0, "upper": 1.0}],
    "parameters": [{"name": "scale", "lower": 0.5, "upper": 2.0, "default": 1.0}],
}


def test_shipped_analytic_experiment_loads_with_overrides():
    exp = load_experiment("analytic_ball", {"minrad.samples": "32", "parameters.scale.default": 1.5})
    assert exp.minrad.samples == 32
    assert exp.parameters.defaults() == {"scale": 1.5}
    assert exp.space.names == ["push_x", "push_y"]


def test_loading_from_a_path(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(BASE))
    exp = load_experiment(path)
    assert exp.name == "t" and exp.space.dimensions[1].one_sided


@pytest.mark.parametrize("override, field", [
    ({"system.dt": -1.0}, "system.dt"),
    ({"minrad.samples": 0}, "minrad.samples"),
    ({"minrad.iterations": "many"}, "minrad.iterations"),
    ({"log.mode": "loud"}, "log.mode"),
    ({"disturbances.b.lower": 0.5}, "disturbances[1]"),
    ({"parameters.scale.default": 9.0}, "parameters[0]"),
    ({"minrad.colour": 1}, "minrad"),
    ({"attractor.type": "strange"}, "attractor.type"),
])
def test_invalid_field_is_named(override, field):
    with pytest.raises(ExperimentError) as err:
        parse_experiment(apply_overrides(BASE, override))
    assert field in str(err.value)


def test_bad_override_path_and_unknown_experiment_are_named():
    with pytest.raises(ExperimentError, match="no entry named 'c'"):
        apply_overrides(BASE, {"disturbances.c.lower": -1})
    with pytest.raises(ExperimentError, match="unknown experiment 'nope'"):
        load_experiment("nope")


def test_missing_required_field_is_named():
    doc = apply_overrides(BASE, {})
    del doc["system"]["t_max"]
    with pytest.raises(ExperimentError, match="system.t_max: required"):
        parse_experiment(doc)
