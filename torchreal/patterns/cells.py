r"""The grid cells of a partition: finer labels for fitting the Fisher projection.

The pattern classes are boxes of very unequal shapes (one may span a knot's whole range, its
neighbour a seventh of it), and a projection fit to separate C such classes has C - 1
directions: too few to keep apart the parts of one class that lie either side of another, and
the class means it separates are poor anchors for the exemplars of a long thin box.

The cells are the boxes of the grid that every cut of the dichotomy draws across the whole
space, each knot's range cut further into ``bins`` equal parts: on knot k the edges are

.. math::

    \{c : \text{a node of the tree cuts knot } k \text{ at } c\} \cup
    \{\theta^{lo}_k + j\,(\theta^{hi}_k - \theta^{lo}_k) / b : j = 1, \dots, b - 1\}.

Every class is a union of cells (a class's faces lie on cuts), so each cell belongs to one
class. A projection fit to separate the occupied cells has as many directions as the cells
less one and follows the knot values across each class; exemplars at the cells' means, each
labelled by its cell's class, tile every class, however it is shaped.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.patterns.design import Dichotomy
from torchreal.patterns.partition import Partition

__all__ = ["MAX_GRID_EXEMPLARS", "cell_edges", "grid_cells", "grid_exemplars", "voronoi_centres"]

MAX_GRID_EXEMPLARS = 1 << 17
"""The most points :func:`grid_exemplars` builds (131072: 2 MB of float32 exemplars for 4
knots). The grid is the product of every knot's centres, so a partition of many classes cut on
every knot would grow it past what a Hamming layer should hold; it is refused instead."""


def cell_edges(partition: Partition | Dichotomy, bins: int = 1) -> list[NDArray[np.float64]]:
    """The inner edges of the cells on every knot (see the module's equation).

    Args:
        partition: the pattern classes (a Dichotomy gives its partition).
        bins: equal parts each knot's range is cut into besides the cuts, ``>= 1``.

    Returns:
        K increasing arrays, knot k's edges strictly inside its range (a knot of zero width
        has none).

    Raises:
        ValueError: ``bins`` below 1 or not an integer.
    """
    if isinstance(bins, bool) or int(bins) != bins or bins < 1:
        raise ValueError(f"bins must be an integer >= 1, received {bins!r}")
    if isinstance(partition, Dichotomy):
        partition = partition.partition
    space, tree = partition.space, partition.tree
    edges = []
    for k in range(space.dim):
        lower, upper = float(space.lower[k]), float(space.upper[k])
        cuts = [float(c) for a, c in zip(tree.axis, tree.cut, strict=True) if a == k]
        even = lower + (upper - lower) * np.arange(1, int(bins)) / int(bins)
        inner = np.unique(np.concatenate([np.asarray(cuts, dtype=np.float64), even]))
        edges.append(inner[(inner > lower) & (inner < upper)])
    return edges


def grid_cells(
    partition: Partition | Dichotomy, patterns: ArrayLike, bins: int = 1
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The cell of each pattern, numbered over the occupied cells, and each cell's class.

    Args:
        partition: the pattern classes (a Dichotomy gives its partition).
        patterns: (N, K) knot values inside the space.
        bins: equal parts each knot's range is cut into besides the cuts (:func:`cell_edges`).

    Returns:
        ``(cells, classes)``: (N,) int64 cells in ``[0, S)``, numbered in the order of the
        grid's cells, and (S,) int64 the class of each cell.

    Raises:
        ValueError: patterns of the wrong shape, or outside the space.

    Example:
        >>> from torchreal.patterns import PiecewiseLinearSpace, SplitTree
        >>> space = PiecewiseLinearSpace([1.0, 2.0], [0.0, 0.0], [1.0, 1.0])
        >>> tree = SplitTree()
        >>> tree.split(0, 0, 0.5)  # knot 0 at 0.5: class 1 the right half
        1
        >>> halves = Partition(space, tree, np.zeros(2), 0.0)
        >>> cells, classes = grid_cells(halves, [[0.2, 0.1], [0.7, 0.9], [0.9, 0.2]], bins=2)
        >>> cells.tolist(), classes.tolist()
        ([0, 2, 1], [0, 1, 1])
    """
    if isinstance(partition, Dichotomy):
        partition = partition.partition
    theta = np.asarray(patterns, dtype=np.float64)
    labels = partition.classify(theta) if theta.ndim == 2 else None
    if labels is None or bool((labels < 0).any()):
        raise ValueError(
            f"patterns must be (N, {partition.space.dim}) knot values inside the space, "
            f"received shape {list(theta.shape)}"
            + ("" if labels is None else f" with {int((labels < 0).sum())} outside")
        )
    flat = np.zeros(theta.shape[0], dtype=np.int64)
    for k, edges in enumerate(cell_edges(partition, bins)):
        flat = flat * (edges.size + 1) + np.searchsorted(edges, theta[:, k], side="right")
    occupied, cells = np.unique(flat, return_inverse=True)
    classes = np.zeros(occupied.size, dtype=np.int64)
    classes[cells] = labels
    return cells.astype(np.int64), classes


def voronoi_centres(edges: ArrayLike, lower: float, upper: float) -> NDArray[np.float64]:
    """Points on ``(lower, upper)`` whose nearest-point boundaries include every one of ``edges``.

    One centre an interval between edges where it can be: each edge e must be the midpoint of
    the centres either side of it, so a centre c in one interval fixes 2e - c in the next. The
    centres are chained left to right over the values every interval so far allows; where a
    chain can go no further, the interval before the edge gets a second centre (their midpoint
    lies inside the interval and cuts nothing). Each chain takes the middle of the values its
    last interval allows.

    Args:
        edges: the inner edges, increasing, strictly inside ``(lower, upper)``.
        lower: the range's start.
        upper: its end.

    Returns:
        The centres, strictly increasing, one or two in each interval.

    Example:
        >>> voronoi_centres([0.25], 0.0, 1.0).tolist()
        [0.125, 0.375]
        >>> voronoi_centres([0.25, 0.5, 0.75], 0.0, 1.0).tolist()
        [0.125, 0.375, 0.625, 0.875]
    """
    inner = np.asarray(edges, dtype=np.float64).ravel()
    bounds = [float(lower), *(float(e) for e in inner), float(upper)]
    intervals = len(bounds) - 1
    centres: list[float] = []
    start, low, high = 0, bounds[0], bounds[1]

    def close(last: int) -> None:
        value = (low + high) / 2.0
        values = [value]
        for k in range(last, start, -1):
            value = 2.0 * bounds[k] - value
            values.append(value)
        values.reverse()
        if start > 0:  # the interval before the chain's first edge: its second centre
            centres.append(2.0 * bounds[start] - values[0])
        centres.extend(values)

    for j in range(1, intervals):
        edge = bounds[j]
        next_low, next_high = max(2.0 * edge - high, edge), min(2.0 * edge - low, bounds[j + 1])
        if next_low < next_high:
            low, high = next_low, next_high
            continue
        close(j - 1)
        start, low, high = j, edge, min(2.0 * edge - centres[-1], bounds[j + 1])
    close(intervals - 1)
    return np.asarray(centres, dtype=np.float64)


def grid_exemplars(
    partition: Partition | Dichotomy,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Points whose nearest-point assignment is the partition's classes exactly, and their classes.

    The product grid of every knot's :func:`voronoi_centres` of its cuts (:func:`cell_edges`):
    the nearest point of a product grid is the nearest centre on each knot separately (the
    squared distance is a sum over knots, and stays one under any scaling of each knot), so
    every point of the space goes to a grid point in the same cell of the cuts, which lies in
    one class. The points are in the space's unit coordinates, where
    :class:`torchreal.nn.PatternRegression` reads the knot values.

    Args:
        partition: the pattern classes (a Dichotomy gives its partition).

    Returns:
        ``(points, classes)``: (E, K) the grid in unit coordinates, E the product of the
        centres' counts, and (E,) int64 the class of each.

    Raises:
        ValueError: a grid of more than :data:`MAX_GRID_EXEMPLARS` points.

    Example:
        >>> from torchreal.patterns import PiecewiseLinearSpace, SplitTree
        >>> space = PiecewiseLinearSpace([1.0, 2.0], [0.0, 0.0], [1.0, 1.0])
        >>> tree = SplitTree()
        >>> tree.split(0, 0, 0.25)
        1
        >>> points, classes = grid_exemplars(Partition(space, tree, np.zeros(2), 0.0))
        >>> points.tolist(), classes.tolist()
        ([[0.125, 0.5], [0.375, 0.5]], [0, 1])
    """
    if isinstance(partition, Dichotomy):
        partition = partition.partition
    space = partition.space
    lower = np.asarray(space.lower, dtype=np.float64)
    width = np.asarray(space.upper, dtype=np.float64) - lower
    axes = []
    for edges, low, span in zip(cell_edges(partition), lower, width, strict=True):
        if span > 0:
            axes.append((voronoi_centres(edges, low, low + span) - low) / span)
        else:  # a knot of zero width: its one value
            axes.append(np.zeros(1))
    counts = [a.size for a in axes]
    if int(np.prod(counts, dtype=np.float64)) > MAX_GRID_EXEMPLARS:
        raise ValueError(
            f"the exemplar grid of this partition would hold {' x '.join(map(str, counts))} "
            f"points, more than {MAX_GRID_EXEMPLARS}: train fewer classes (data.max_regions) "
            "or leave model.regression out"
        )
    mesh = np.meshgrid(*axes, indexing="ij")
    points = np.stack([m.ravel() for m in mesh], axis=1)
    return points, partition.classify(lower + points * width)
