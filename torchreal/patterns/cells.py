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

__all__ = ["cell_edges", "grid_cells"]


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
