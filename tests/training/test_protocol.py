"""The protocol's grid for the smooth test curves, on any knots."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torchreal.data import SmoothCurves
from torchreal.patterns import PiecewiseLinearSpace
from torchreal.sim import SpaceStation
from torchreal.training.protocol import fine_grid


def test_the_even_grid_is_kept_and_knots_off_it_are_added():
    knots = SpaceStation().knots  # multiples of the 24-knot grid's step: nothing to add
    np.testing.assert_array_equal(fine_grid(knots, 24), np.linspace(0.0, 6e-4, 25)[1:])
    uneven = np.array([1.21e-5, 3.09e-5, 7.11e-5, 1.95e-4])
    grid = fine_grid(uneven, 24)
    assert grid.size == 27 and np.all(np.diff(grid) > 0) and grid[-1] == uneven[-1]
    assert all(np.isin(uneven, grid))


def _smooth_labels(knots, count):
    coarse = PiecewiseLinearSpace(knots, 0.2 * knots, 3.0 * knots)
    grid = fine_grid(knots, count)
    fine = PiecewiseLinearSpace(grid, 0.2 * grid, 3.0 * grid)
    curves = SmoothCurves(fine, coarse, 5, seed=1)
    return grid, curves


@pytest.mark.parametrize("scale", [0.05, 1.15, 0.15])
def test_knots_an_ulp_off_the_even_grid_are_the_grids_own(scale):
    # x * [1, 2, 3, 4] with x = 0.05, 1.15, 0.15: linspace lands an ulp beside some knots
    # (these ended the job with a traceback before).
    knots = scale * np.array([1.0, 2.0, 3.0, 4.0])
    grid, curves = _smooth_labels(knots, 24)
    assert np.isin(knots, grid).all()
    index = [int(np.flatnonzero(grid == k)[0]) for k in knots]
    np.testing.assert_array_equal(curves.label_patterns, curves.patterns[:, index])


@settings(max_examples=200, deadline=None)
@given(
    knots=st.lists(
        st.floats(min_value=1e-6, max_value=1e3, allow_nan=False, allow_infinity=False),
        min_size=1,
        max_size=8,
        unique=True,
    ),
    count=st.integers(min_value=1, max_value=64),
    multiple=st.booleans(),
)
def test_the_fine_grid_holds_every_knot_exactly(knots, count, multiple):
    knots = np.sort(np.asarray(knots))
    if multiple:  # the form x * [1, ..., K] that users write
        knots = knots[0] * np.arange(1, knots.size + 1)
    if np.any(np.diff(knots) <= 1e-9 * knots[1:]):
        return  # knots closer than the snapping tolerance are not a grid anyone writes
    grid, curves = _smooth_labels(knots, count)
    assert np.all(np.diff(grid) > 0) and grid[-1] == knots[-1] and grid.size >= count
    assert np.isin(knots, grid).all()
    index = [int(np.flatnonzero(grid == k)[0]) for k in knots]
    np.testing.assert_array_equal(curves.label_patterns, curves.patterns[:, index])
