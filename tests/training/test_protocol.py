"""The protocol's grid for the smooth test curves."""

import numpy as np

from torchreal.sim import SpaceStation
from torchreal.training.protocol import fine_grid


def test_the_even_grid_is_kept_and_knots_off_it_are_added():
    knots = SpaceStation().knots  # multiples of the 24-knot grid's step: nothing to add
    np.testing.assert_array_equal(fine_grid(knots, 24), np.linspace(0.0, 6e-4, 25)[1:])
    uneven = np.array([1.21e-5, 3.09e-5, 7.11e-5, 1.95e-4])
    grid = fine_grid(uneven, 24)
    assert grid.size == 27 and np.all(np.diff(grid) > 0) and grid[-1] == uneven[-1]
    assert all(np.isin(uneven, grid))
