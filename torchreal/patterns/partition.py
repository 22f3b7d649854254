"""The pattern classes: disjoint boxes of the parameter space and the tree of cuts behind them.

A :class:`Partition` is what a trained model needs of the dichotomy: the space's bounds, the
split tree and each region's variation, a few kilobytes. The simulations the dichotomy made are
not part of it (they belong to :class:`~torchreal.patterns.Dichotomy`). Its file is one JSON
document, ``torchreal.partition/2``, whose SHA-256 covers every field read back, and
:meth:`Partition.from_dict` refuses any tree that is not a well-formed binary partition of the
box (cycles, shared or orphaned nodes, leaves numbered twice, cuts outside their box).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal._io import atomic_write
from torchreal.patterns.region import Region, SplitTree
from torchreal.sim._space import PiecewiseLinearSpace

__all__ = ["FORMAT", "Partition"]

FORMAT = "torchreal.partition/2"
"""The file format :meth:`Partition.save` writes and :meth:`Partition.load` reads."""


def canonical_json(data: Any) -> str:
    """``data`` as JSON with sorted keys and no whitespace: the text a checksum is taken of."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)


def _digest(data: Any) -> str:
    return hashlib.sha256(canonical_json(data).encode()).hexdigest()


def _float_list(data: dict[str, Any], key: str) -> list[float]:
    values = data.get(key)
    if not isinstance(values, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in values
    ):
        raise ValueError(f"field {key!r} must be a list of numbers, received {values!r}")
    return [float(v) for v in values]


@dataclass(frozen=True, eq=False)
class Partition:
    """Disjoint regions of a parameter space that cover it: the pattern classes.

    Attributes:
        space: the parameter space partitioned.
        tree: the cuts; its leaves are :attr:`regions`, in order.
        variations: (R,) variation of each region's samples when the dichotomy stopped.
        threshold: the absolute variation threshold the dichotomy used.
        info: settings and statistics of the run (JSON-ready).
    """

    space: PiecewiseLinearSpace
    tree: SplitTree
    variations: NDArray[np.float64]
    threshold: float
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.tree.validate(self.space.dim)
        self.regions  # noqa: B018 - walks the tree and checks every cut lies inside its box
        variations = np.asarray(self.variations, dtype=np.float64)
        if variations.shape != (self.num_classes,):
            raise ValueError(
                f"variations must have one value per region ({self.num_classes},), "
                f"received shape {variations.shape}"
            )
        object.__setattr__(self, "variations", variations)

    # -- classes --------------------------------------------------------------------------------

    @property
    def num_classes(self) -> int:
        """R, the number of regions."""
        return self.tree.num_leaves

    @property
    def regions(self) -> list[Region]:
        """The R regions, boxes with ``.lower`` and ``.upper`` (K,), in class order.

        Raises:
            ValueError: a cut that does not lie strictly inside the box of its node.
        """
        boxes: list[Region | None] = [None] * self.num_classes
        stack = [(0, Region(self.space.lower.copy(), self.space.upper.copy()))]
        while stack:  # the tree is validated acyclic, so this visits each node once
            node, box = stack.pop()
            axis = self.tree.axis[node]
            if axis < 0:
                boxes[self.tree.leaf[node]] = box
                continue
            cut = self.tree.cut[node]
            if not box.lower[axis] < cut < box.upper[axis]:
                raise ValueError(
                    f"malformed split tree: node {node} cuts knot {axis} at {cut!r}, outside its "
                    f"box ({box.lower[axis]!r}, {box.upper[axis]!r})"
                )
            left, right = box.split(axis, cut)
            stack += [(self.tree.left[node], left), (self.tree.right[node], right)]
        return [box for box in boxes if box is not None]

    def classify(self, theta: ArrayLike) -> NDArray[np.int64]:
        """Class of each pattern (N, K) or (K,) -> (N,) int64, -1 outside the space."""
        theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
        if theta.ndim != 2 or theta.shape[1] != self.space.dim:
            raise ValueError(
                f"theta must be (N, {self.space.dim}) knot values, got shape {theta.shape}"
            )
        labels = self.tree.classify(theta)
        labels[~self.space.contains(theta)] = -1
        return labels

    # -- files ----------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The partition as JSON-ready data (what :meth:`from_dict` reads)."""
        return {
            "knots": self.space.knots.tolist(),
            "lower": self.space.lower.tolist(),
            "upper": self.space.upper.tolist(),
            # Only an unknown of several curves says how its knots divide among them.
            **({"sizes": list(self.space.sizes)} if self.space.num_curves > 1 else {}),
            "tree": self.tree.to_dict(),
            "variations": self.variations.tolist(),
            # NaN (no threshold: the dichotomy stopped at its region count) as null: NaN is no
            # JSON number, and a model directory refuses files that hold it.
            "threshold": None if math.isnan(self.threshold) else self.threshold,
            "info": self.info,
        }

    @classmethod
    def from_dict(cls, data: Any) -> Partition:
        """Rebuild a partition from :meth:`to_dict`, checking every field.

        Raises:
            ValueError: a missing or mistyped field, bounds that are not a space, or a tree that
                is not a binary partition of the box; the message names the field or node.
        """
        if not isinstance(data, dict):
            raise ValueError(f"a partition must be a JSON object, received {type(data).__name__}")
        missing = sorted({"knots", "lower", "upper", "tree", "variations", "threshold"} - set(data))
        if missing:
            raise ValueError(f"the partition lacks the fields {missing}")
        sizes = data.get("sizes")
        counts = isinstance(sizes, list) and all(
            isinstance(n, int) and not isinstance(n, bool) for n in sizes
        )
        if sizes is not None and not counts:
            raise ValueError(f"field 'sizes' must be a list of knot counts, received {sizes!r}")
        space = PiecewiseLinearSpace(
            _float_list(data, "knots"),
            _float_list(data, "lower"),
            _float_list(data, "upper"),
            sizes=sizes,
        )
        threshold = math.nan if data["threshold"] is None else data["threshold"]
        if not isinstance(threshold, int | float) or isinstance(threshold, bool):
            raise ValueError(f"field 'threshold' must be a number, received {threshold!r}")
        info = data.get("info", {})
        if not isinstance(info, dict):
            raise ValueError(f"field 'info' must be an object, received {info!r}")
        return cls(
            space=space,
            tree=SplitTree.from_dict(data["tree"]),
            variations=np.array(_float_list(data, "variations")),
            threshold=float(threshold),
            info=dict(info),
        )

    def to_json(self) -> str:
        """The file's text: the partition and the SHA-256 of its canonical JSON."""
        content = self.to_dict()
        document = {"format": FORMAT, "sha256": _digest(content), "partition": content}
        return json.dumps(document, indent=1, sort_keys=True)

    @classmethod
    def from_json(cls, text: str, *, source: str = "partition") -> Partition:
        """Parse :meth:`to_json`'s text, checking the format, the checksum and every field.

        Args:
            text: the file's text.
            source: how to name the file in error messages.

        Raises:
            ValueError: not JSON, another format, a checksum that does not match (the file was
                edited or damaged), or a malformed partition; the message starts with ``source``.
        """
        try:
            document = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"{source}: not a partition file (invalid JSON: {error})") from None
        if not isinstance(document, dict) or document.get("format") != FORMAT:
            found = document.get("format") if isinstance(document, dict) else None
            raise ValueError(
                f"{source}: not a {FORMAT} file (format {found!r}; a partition written by an "
                "older torchreal must be designed again)"
            )
        content = document.get("partition")
        if _digest(content) != document.get("sha256"):
            raise ValueError(
                f"{source}: the partition does not match its SHA-256 (the file was edited or "
                "damaged)"
            )
        try:
            return cls.from_dict(content)
        except ValueError as error:
            raise ValueError(f"{source}: {error}") from None

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the partition to ``path`` (ending in .json), atomically."""
        path = Path(path)
        if path.suffix != ".json":
            raise ValueError(f"path must end in .json, got {str(path)!r}")
        text = self.to_json()
        return atomic_write(path, lambda file: file.write(text.encode()))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Partition:
        """Read a partition written by :meth:`save`, checking it whole (see :meth:`from_json`).

        Raises:
            FileNotFoundError: no file at ``path``.
            ValueError: the path does not end in .json, or the file is not a valid partition.
        """
        path = Path(path)
        if path.suffix != ".json":
            raise ValueError(f"path must end in .json, got {str(path)!r}")
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as error:
            raise ValueError(f"{path}: not a partition file (not UTF-8 text: {error})") from None
        return cls.from_json(text, source=str(path))

    def __repr__(self) -> str:
        threshold = "nan" if math.isnan(self.threshold) else f"{self.threshold:.3g}"
        return (
            f"Partition({self.num_classes} classes over {self.space.dim} knots, "
            f"threshold {threshold})"
        )
