import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torchreal.patterns import PiecewiseLinearSpace, piecewise_linear

KNOTS = np.array([1.0, 2.0, 4.0])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=3, max_size=3), st.floats(-8, 8))
def test_piecewise_linear_is_odd_through_knots_and_flat_outside(values, x):
    values = np.array(values)
    f = lambda z: piecewise_linear(KNOTS, values, np.array([z]))[0]  # noqa: E731
    assert f(x) == pytest.approx(-f(-x))
    assert f(0.0) == 0.0
    for k, v in zip(KNOTS, values, strict=True):
        assert f(k) == pytest.approx(v)
    assert f(max(abs(x), 4.0) + 1.0) == pytest.approx(values[-1])


def test_piecewise_linear_matches_numpy_interp_and_broadcasts():
    values = np.array([[1.0, 0.5, 3.0], [2.0, 2.0, 2.0]])
    x = np.linspace(-6, 6, 101)
    out = piecewise_linear(KNOTS, values, x)
    assert out.shape == (2, 101)
    for row, v in zip(out, values, strict=True):
        expected = np.sign(x) * np.interp(np.abs(x), np.r_[0, KNOTS], np.r_[0, v])
        np.testing.assert_allclose(row, expected, rtol=0, atol=1e-14)


def test_space_samples_uniformly_inside_and_contains():
    space = PiecewiseLinearSpace(KNOTS, [0, 1, 2], [1, 3, 6])
    theta = space.sample(4000, np.random.default_rng(1))
    assert theta.shape == (4000, 3)
    assert space.contains(theta).all()
    np.testing.assert_allclose(theta.mean(0), [0.5, 2, 4], atol=0.06)
    assert not space.contains(np.array([0.5, 0.5, 3.0]))
    assert space.sample(2, 7).tolist() == space.sample(2, 7).tolist()


@pytest.mark.parametrize(
    ("knots", "lower", "upper", "match"),
    [
        ([1, 1, 2], [0, 0, 0], [1, 1, 1], "strictly increasing"),
        ([0, 1, 2], [0, 0, 0], [1, 1, 1], "positive"),
        ([1, 2, 3], [0, 0], [1, 1, 1], "lower must have shape"),
        ([1, 2, 3], [0, 2, 0], [1, 1, 1], "upper must be >= lower"),
        ([1, 2, 3], [0, np.nan, 0], [1, 1, 1], "NaN"),
    ],
)
def test_space_rejects_bad_bounds(knots, lower, upper, match):
    with pytest.raises(ValueError, match=match):
        PiecewiseLinearSpace(knots, lower, upper)


def test_unbounded_space_refuses_to_sample():
    space = PiecewiseLinearSpace(KNOTS, [0, 0, 0], [np.inf] * 3)
    with pytest.raises(ValueError, match="unbounded"):
        space.sample(1)
