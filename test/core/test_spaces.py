"""Disturbance/parameter spaces: normalisation round trip, folding, errors that name the item."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustness_ros.core.model.spaces import Dimension, DisturbanceSpace, Parameter, ParameterSpace, SpaceError

SPACE = DisturbanceSpace([Dimension("push_x", -200.0, 100.0, unit="N"), Dimension("height", 0.0, 0.5, unit="m"),
                          Dimension("tilt", -0.3, 0.0)])


def test_to_physical_scales_each_side_by_its_bound():
    s = SPACE.to_physical([[0.5, 0.5, -0.5], [-0.5, 1.0, 1.0]])
    np.testing.assert_allclose(s, [[50.0, 0.25, -0.15], [-100.0, 0.5, -0.3]])


def test_one_sided_dimensions_fold_negative_u():
    np.testing.assert_allclose(SPACE.to_physical([0.0, -0.4, 0.0]), SPACE.to_physical([0.0, 0.4, 0.0]))
    assert SPACE.dimensions[1].one_sided and SPACE.dimensions[2].one_sided and not SPACE.dimensions[0].one_sided


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3))
def test_round_trip_two_sided_exact_one_sided_folded(u):
    u = np.array(u)
    back = SPACE.to_normalized(SPACE.to_physical(u))
    assert back[0] == pytest.approx(u[0], abs=1e-12)
    assert back[1:] == pytest.approx(np.abs(u[1:]), abs=1e-12)  # folded onto the positive side


@pytest.mark.parametrize("kwargs, words", [
    ({"name": "f", "lower": 1.0, "upper": 2.0}, ["'f'", "lower", "<= 0"]),
    ({"name": "f", "lower": -1.0, "upper": -0.5}, ["'f'", "upper", ">= 0"]),
    ({"name": "f", "lower": 0.0, "upper": 0.0}, ["'f'", "empty"]),
    ({"name": "f", "lower": float("nan"), "upper": 1.0}, ["'f'", "lower", "finite"]),
    ({"name": "", "lower": -1.0, "upper": 1.0}, ["name"]),
])
def test_invalid_dimension_is_named(kwargs, words):
    with pytest.raises(SpaceError) as err:
        Dimension(**kwargs)
    for w in words:
        assert w in str(err.value)


def test_wrong_vector_size_and_duplicates_are_named():
    with pytest.raises(SpaceError, match="3 components"):
        SPACE.to_physical([0.1, 0.2])
    with pytest.raises(SpaceError, match="duplicate"):
        DisturbanceSpace([Dimension("a", -1, 1), Dimension("a", -1, 1)])
    with pytest.raises(SpaceError, match="unknown disturbance"):
        SPACE.vector({"push_y": 1.0})
    np.testing.assert_allclose(SPACE.vector({"height": 0.2}), [0.0, 0.2, 0.0])


def test_parameter_space_normalises_and_resolves_with_named_errors():
    p = ParameterSpace([Parameter("damping", 0.1, 0.5, default=0.2, unit="N s/m"), Parameter("mass", 1.0, 3.0)])
    np.testing.assert_allclose(p.to_normalized(p.to_physical([0.25, 0.5])), [0.25, 0.5])
    assert p.resolve({"mass": 2.5}) == {"damping": 0.2, "mass": 2.5}
    with pytest.raises(SpaceError, match=r"'damping' = 0.9 is outside its bounds \[0.1, 0.5\]"):
        p.resolve({"damping": 0.9})
    with pytest.raises(SpaceError, match="unknown parameter 'stiffness'"):
        p.resolve({"stiffness": 1.0})
    with pytest.raises(SpaceError, match="default 5.0 is outside"):
        Parameter("k", 0.0, 1.0, default=5.0)
