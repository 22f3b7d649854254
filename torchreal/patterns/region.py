"""Boxes of the parameter space and the binary tree of cuts that splits it into them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Region", "SplitTree"]


@dataclass(frozen=True)
class Region:
    """An axis-aligned box of knot values, one pattern class.

    Attributes:
        lower: (K,) lower corner.
        upper: (K,) upper corner.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    @property
    def centre(self) -> NDArray[np.float64]:
        """(K,) the box's centre: the curve through the middle of the class's band."""
        return 0.5 * (self.lower + self.upper)

    def sample(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """Draw ``n`` patterns uniformly from the box, (n, K)."""
        return self.lower + rng.random((int(n), self.lower.size)) * (self.upper - self.lower)

    def split(self, axis: int, cut: float) -> tuple[Region, Region]:
        """The two boxes either side of ``theta[axis] = cut``."""
        upper, lower = self.upper.copy(), self.lower.copy()
        upper[axis], lower[axis] = cut, cut
        return Region(self.lower, upper), Region(lower, self.upper)


@dataclass
class SplitTree:
    """The dichotomy's cuts as a binary tree; its leaves are the regions, numbered in order.

    Node n is a leaf when ``axis[n] == -1`` (``leaf[n]`` is then its region index), otherwise
    patterns with ``theta[axis[n]] < cut[n]`` go to ``left[n]`` and the others to ``right[n]``.
    A pattern on a cut belongs to exactly one side, so the regions are disjoint and cover the box.
    """

    axis: list[int] = field(default_factory=lambda: [-1])
    cut: list[float] = field(default_factory=lambda: [0.0])
    left: list[int] = field(default_factory=lambda: [-1])
    right: list[int] = field(default_factory=lambda: [-1])
    leaf: list[int] = field(default_factory=lambda: [0])

    def split(self, region: int, axis: int, cut: float) -> int:
        """Split the leaf of ``region`` at ``theta[axis] = cut``; return the new region's index.

        The left child keeps the index ``region``; the right child gets the next free one.
        """
        node = self.leaf.index(region)
        new_region = max(self.leaf) + 1
        for child_region in (region, new_region):
            self.axis.append(-1)
            self.cut.append(0.0)
            self.left.append(-1)
            self.right.append(-1)
            self.leaf.append(child_region)
        self.axis[node], self.cut[node], self.leaf[node] = axis, float(cut), -1
        self.left[node], self.right[node] = len(self.axis) - 2, len(self.axis) - 1
        return new_region

    def classify(self, theta: ArrayLike) -> NDArray[np.int64]:
        """Region index of each pattern (N, K) -> (N,) int64 (no bounds check here)."""
        theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
        nodes = np.zeros(theta.shape[0], dtype=np.int64)
        axis, cut = np.asarray(self.axis), np.asarray(self.cut)
        left, right = np.asarray(self.left), np.asarray(self.right)
        inner = axis[nodes] >= 0
        while inner.any():
            i = np.flatnonzero(inner)
            n = nodes[i]
            go_left = theta[i, axis[n]] < cut[n]
            nodes[i] = np.where(go_left, left[n], right[n])
            inner = axis[nodes] >= 0
        return np.asarray(self.leaf, dtype=np.int64)[nodes]

    def to_dict(self) -> dict[str, list[int] | list[float]]:
        """The tree as JSON-ready lists."""
        return {
            "axis": self.axis,
            "cut": self.cut,
            "left": self.left,
            "right": self.right,
            "leaf": self.leaf,
        }

    @classmethod
    def from_dict(cls, data: dict[str, list[int] | list[float]]) -> SplitTree:
        """Rebuild a tree from :meth:`to_dict`, checking that it is well formed."""
        try:
            tree = cls(
                axis=[int(a) for a in data["axis"]],
                cut=[float(c) for c in data["cut"]],
                left=[int(n) for n in data["left"]],
                right=[int(n) for n in data["right"]],
                leaf=[int(r) for r in data["leaf"]],
            )
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"malformed split tree: {error}") from error
        sizes = {len(tree.axis), len(tree.cut), len(tree.left), len(tree.right), len(tree.leaf)}
        leaves = sorted(r for a, r in zip(tree.axis, tree.leaf, strict=True) if a < 0)
        if len(sizes) != 1 or leaves != list(range(len(leaves))):
            raise ValueError("malformed split tree: inconsistent node lists or region numbering")
        return tree
