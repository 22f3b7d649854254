"""The grid cells of a partition (every cut on every knot, each cell inside one class) and its
exemplar grid (nearest-point assignment is the partition's classes exactly)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torchreal.patterns import (
    Partition,
    PiecewiseLinearSpace,
    SplitTree,
    cell_edges,
    dichotomy,
    grid_cells,
    grid_exemplars,
    voronoi_centres,
)

SPACE = PiecewiseLinearSpace([1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [1.0, 2.0, 4.0])


def _partition() -> Partition:
    """Knot 0 cut at 0.5; its right half cut on knot 2 at 1.0: three classes."""
    tree = SplitTree()
    tree.split(0, 0, 0.5)
    tree.split(1, 2, 1.0)
    return Partition(SPACE, tree, np.zeros(3), 0.0)


def test_the_edges_are_the_cuts_and_the_even_bins():
    edges = cell_edges(_partition(), bins=2)
    assert [e.tolist() for e in edges] == [[0.5], [1.0], [1.0, 2.0]]  # 1.0 once on knot 2
    assert [e.tolist() for e in cell_edges(_partition())] == [[0.5], [], [1.0]]


def test_each_cell_lies_in_one_class_and_the_cells_count_as_the_grid():
    partition = _partition()
    theta = SPACE.lower + np.random.default_rng(0).random((4000, 3)) * (SPACE.upper - SPACE.lower)
    for bins, grid in ((1, 2 * 1 * 2), (2, 2 * 2 * 3), (3, 4 * 3 * 4)):
        cells, classes = grid_cells(partition, theta, bins)
        assert cells.min() == 0 and cells.max() == classes.size - 1 == grid - 1
        np.testing.assert_array_equal(classes[cells], partition.classify(theta))
    # Knot 2's cut at 1.0 runs through class 0 too: class 0 holds two cells at bins=1.
    _, classes = grid_cells(partition, theta, 1)
    assert np.bincount(classes).tolist() == [2, 1, 1]


def test_the_cells_of_a_dichotomy_refine_its_classes():
    space = PiecewiseLinearSpace([1.0, 2.0], [0.1, 0.1], [1.0, 2.0])

    def simulate(theta):  # a decay whose rate follows both knots, the second more
        t = np.linspace(0.0, 1.0, 64)
        return np.exp(-(theta[:, :1] + 3.0 * theta[:, 1:]) * t[None, :])

    designed = dichotomy(
        space, simulate, features=np.log, samples_per_region=8, max_regions=4, progress=False
    )
    cells, classes = grid_cells(designed, designed.samples)
    np.testing.assert_array_equal(classes[cells], designed.labels)
    assert np.unique(classes).tolist() == list(range(designed.num_classes))


@pytest.mark.parametrize("bins", [0, 1.5, True])
def test_bins_must_be_a_positive_integer(bins):
    with pytest.raises(ValueError, match="bins must be an integer >= 1"):
        grid_cells(_partition(), [[0.1, 0.1, 0.1]], bins)


def test_patterns_outside_the_space_are_refused():
    with pytest.raises(ValueError, match="inside the space, received shape \\[1, 3\\] with 1"):
        grid_cells(_partition(), [[0.1, 0.1, 9.0]])
    with pytest.raises(ValueError, match="received shape \\[3\\]"):
        grid_cells(_partition(), [0.1, 0.1, 0.1])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.001, 0.999), max_size=8, unique=True))
def test_every_edge_is_a_midpoint_of_neighbouring_centres(edges):
    edges = np.unique(np.round(edges, 6))
    centres = voronoi_centres(edges, 0.0, 1.0)
    assert np.all(np.diff(centres) > 0) and centres[0] > 0.0 and centres[-1] < 1.0
    midpoints = (centres[1:] + centres[:-1]) / 2.0
    for edge in edges:
        assert np.abs(midpoints - edge).min() < 1e-9
    counts = np.histogram(centres, np.concatenate([[0.0], edges, [1.0]]))[0]
    assert counts.min() >= 1 and counts.max() <= 2  # one or two centres an interval


def _nearest(points, theta_unit):
    return ((theta_unit[:, None, :] - points[None]) ** 2).sum(-1).argmin(1)


def test_the_nearest_grid_exemplar_is_the_partitions_class():
    partition = _partition()
    points, classes = grid_exemplars(partition)
    assert points.shape == (2 * 1 * 2, 3)  # one cut on knots 0 and 2, none on knot 1
    rng = np.random.default_rng(0)
    unit = rng.random((4000, 3))
    theta = SPACE.lower + unit * (SPACE.upper - SPACE.lower)
    np.testing.assert_array_equal(classes[_nearest(points, unit)], partition.classify(theta))


def test_the_nearest_grid_exemplar_is_a_dichotomys_class():
    space = PiecewiseLinearSpace([1.0, 2.0, 3.0], [0.1, 0.1, 0.1], [1.0, 2.0, 3.0])

    def simulate(theta):  # a decay whose rate follows every knot, unequally
        t = np.linspace(0.0, 1.0, 64)
        return np.exp(-(theta @ np.array([[1.0], [3.0], [0.5]])) * t[None, :])

    designed = dichotomy(
        space, simulate, features=np.log, samples_per_region=8, max_regions=8, progress=False
    )
    points, classes = grid_exemplars(designed)
    unit = np.random.default_rng(1).random((4000, 3))
    theta = space.lower + unit * (space.upper - space.lower)
    np.testing.assert_array_equal(classes[_nearest(points, unit)], designed.classify(theta))


def test_a_grid_too_large_for_a_hamming_layer_is_refused():
    space = PiecewiseLinearSpace([1.0, 2.0, 3.0, 4.0], [0.0] * 4, [1.0] * 4)
    tree = SplitTree()
    leaf = 0
    for axis in range(4):  # 20 cuts on every knot, each at a point the others leave free
        for j in range(20):
            leaf = tree.split(leaf, axis, (j + 1) / 21.5)
    partition = Partition(space, tree, np.zeros(tree.num_leaves), 0.0)
    with pytest.raises(ValueError, match="the exemplar grid of this partition would hold"):
        grid_exemplars(partition)
