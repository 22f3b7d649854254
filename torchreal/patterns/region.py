"""Boxes of the parameter space and the binary tree of cuts that splits it into them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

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

    @property
    def num_leaves(self) -> int:
        """R, the number of leaves (regions)."""
        return sum(1 for a in self.axis if a < 0)

    def validate(self, dim: int) -> None:
        """Check that the tree is a binary partition over ``dim`` knot axes.

        Every node is reached exactly once from the root (no cycle, no shared child, no
        orphan), an inner node has an axis in ``[0, dim)``, a finite cut and two children, a
        leaf has neither, and the leaves are numbered 0 ... R - 1, each once.

        Raises:
            ValueError: naming the first node that breaks a rule.
        """
        nodes = len(self.axis)
        lengths = [len(self.axis), len(self.cut), len(self.left), len(self.right), len(self.leaf)]
        if nodes == 0 or set(lengths) != {nodes}:
            raise ValueError(
                "malformed split tree: the lists axis, cut, left, right and leaf must be "
                f"non-empty and of one length, received lengths {lengths}"
            )
        seen = [False] * nodes
        stack = [0]
        while stack:
            node = stack.pop()
            if seen[node]:
                raise ValueError(
                    f"malformed split tree: node {node} is reached twice (a cycle or a shared "
                    "child)"
                )
            seen[node] = True
            axis, left, right = self.axis[node], self.left[node], self.right[node]
            if axis < 0:
                if axis != -1 or left != -1 or right != -1 or self.leaf[node] < 0:
                    raise ValueError(
                        f"malformed split tree: leaf node {node} must have axis -1, no children "
                        f"and a region index >= 0, received axis {axis}, children "
                        f"({left}, {right}), region {self.leaf[node]}"
                    )
                continue
            if axis >= dim or self.leaf[node] != -1 or not math.isfinite(self.cut[node]):
                raise ValueError(
                    f"malformed split tree: inner node {node} needs an axis in [0, {dim}), a "
                    f"finite cut and region -1, received axis {axis}, cut {self.cut[node]!r}, "
                    f"region {self.leaf[node]}"
                )
            for child in (left, right):
                if not 0 <= child < nodes:
                    raise ValueError(
                        f"malformed split tree: node {node} has child {child}, not a node "
                        f"(0 ... {nodes - 1})"
                    )
            stack += [right, left]
        if not all(seen):
            raise ValueError(
                f"malformed split tree: node {seen.index(False)} is not reached from the root"
            )
        leaves = sorted(r for a, r in zip(self.axis, self.leaf, strict=True) if a < 0)
        if leaves != list(range(len(leaves))):
            raise ValueError(
                f"malformed split tree: the leaves must be numbered 0 ... R - 1 once each, "
                f"received {leaves}"
            )

    def classify(self, theta: ArrayLike) -> NDArray[np.int64]:
        """Region index of each pattern (N, K) -> (N,) int64 (no bounds check here).

        The descent takes at most one step per node, so even a tree that skipped
        :meth:`validate` cannot loop forever.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
        nodes = np.zeros(theta.shape[0], dtype=np.int64)
        axis, cut = np.asarray(self.axis), np.asarray(self.cut)
        left, right = np.asarray(self.left), np.asarray(self.right)
        inner = axis[nodes] >= 0
        for _ in range(len(self.axis)):
            if not inner.any():
                break
            i = np.flatnonzero(inner)
            n = nodes[i]
            go_left = theta[i, axis[n]] < cut[n]
            nodes[i] = np.where(go_left, left[n], right[n])
            inner = axis[nodes] >= 0
        else:
            if inner.any():
                raise ValueError("malformed split tree: the descent does not reach a leaf")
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
    def from_dict(cls, data: Any) -> SplitTree:
        """Rebuild a tree from :meth:`to_dict`: integer and number lists of one length.

        The structure itself is checked by :meth:`validate` (the number of axes is not known
        here); :class:`~torchreal.patterns.Partition` calls it.
        """
        if not isinstance(data, dict):
            raise ValueError(f"malformed split tree: expected an object, received {data!r}")
        lists: dict[str, list[Any]] = {}
        for key in ("axis", "cut", "left", "right", "leaf"):
            values = data.get(key)
            if not isinstance(values, list):
                raise ValueError(f"malformed split tree: field {key!r} must be a list")
            number = (int, float) if key == "cut" else (int,)
            if not all(isinstance(v, number) and not isinstance(v, bool) for v in values):
                kind = "numbers" if key == "cut" else "integers"
                raise ValueError(f"malformed split tree: field {key!r} must hold {kind}")
            lists[key] = values
        return cls(
            axis=[int(a) for a in lists["axis"]],
            cut=[float(c) for c in lists["cut"]],
            left=[int(n) for n in lists["left"]],
            right=[int(n) for n in lists["right"]],
            leaf=[int(r) for r in lists["leaf"]],
        )
