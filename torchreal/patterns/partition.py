"""The pattern classes the dichotomy found, with the simulations it made, saved without pickle."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal._io import atomic_write, save_npz
from torchreal.patterns.region import Region, SplitTree
from torchreal.patterns.space import PiecewiseLinearSpace

__all__ = ["Partition"]

_FORMAT = "torchreal.partition/1"


def _digest(arrays: dict[str, NDArray[Any]]) -> str:
    digest = hashlib.sha256()
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


@dataclass
class Partition:
    """Disjoint regions of a parameter space, the pattern classes, and the samples behind them.

    Attributes:
        space: the parameter space partitioned.
        tree: the cuts; its leaves are :attr:`regions`, in order.
        samples: (N, K) every pattern the dichotomy simulated.
        responses: (N, T) their clean responses.
        features: (N, d) the feature vectors the dichotomy measured variation on (by default
            the 256-point log-power decay).
        labels: (N,) int64 region of each sample.
        variations: (R,) variation of each region's samples (mean squared distance of their
            feature vectors from their mean).
        threshold: the absolute variation threshold used.
        info: settings and statistics of the run (JSON-ready).
    """

    space: PiecewiseLinearSpace
    tree: SplitTree
    samples: NDArray[np.float64]
    responses: NDArray[np.float64]
    features: NDArray[np.float64]
    labels: NDArray[np.int64]
    variations: NDArray[np.float64]
    threshold: float
    info: dict[str, Any] = field(default_factory=dict)

    # -- classes --------------------------------------------------------------------------------

    @property
    def num_classes(self) -> int:
        """R, the number of regions."""
        return int(self.variations.shape[0])

    @property
    def regions(self) -> list[Region]:
        """The R regions, boxes with ``.lower`` and ``.upper`` (K,), in class order."""
        boxes: list[Region | None] = [None] * self.num_classes

        def walk(node: int, box: Region) -> None:
            axis = self.tree.axis[node]
            if axis < 0:
                boxes[self.tree.leaf[node]] = box
                return
            left, right = box.split(axis, self.tree.cut[node])
            walk(self.tree.left[node], left)
            walk(self.tree.right[node], right)

        walk(0, Region(self.space.lower.copy(), self.space.upper.copy()))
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

    # -- scatter (eqs. 1-4) ---------------------------------------------------------------------

    def _scatters(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        import torch

        from torchreal.nn.fisher import scatter_matrices

        within, between = scatter_matrices(
            torch.from_numpy(self.features), torch.from_numpy(self.labels), self.num_classes
        )
        return within.numpy(), between.numpy()

    @property
    def within_class_scatter(self) -> NDArray[np.float64]:
        r"""(d, d) :math:`S_w = \frac1N \sum_i \sum_{j \in i} (X_j - M_i)(X_j - M_i)^T` (eq. 1)."""
        return self._scatters()[0]

    @property
    def between_class_scatter(self) -> NDArray[np.float64]:
        r"""(d, d) :math:`S_b = \sum_i \frac{N_i}{N} (M_i - M_0)(M_i - M_0)^T` (eq. 2)."""
        return self._scatters()[1]

    # -- files ----------------------------------------------------------------------------------

    def _arrays(self) -> dict[str, NDArray[Any]]:
        return {
            "knots": self.space.knots,
            "lower": self.space.lower,
            "upper": self.space.upper,
            "samples": self.samples,
            "responses": self.responses,
            "features": self.features,
            "labels": self.labels,
            "variations": self.variations,
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``path`` (.json: tree, settings, checksum) and the arrays beside it (.npz).

        Both are written atomically, the arrays first, so a reader never pairs a new JSON with
        old arrays: the JSON holds the arrays' SHA-256.
        """
        path = Path(path)
        if path.suffix != ".json":
            raise ValueError(f"path must end in .json, got {str(path)!r}")
        arrays = self._arrays()
        save_npz(path.with_suffix(".npz"), **arrays)
        meta = {
            "format": _FORMAT,
            "arrays": path.with_suffix(".npz").name,
            "sha256": _digest(arrays),
            "threshold": self.threshold,
            "tree": self.tree.to_dict(),
            "info": self.info,
        }
        text = json.dumps(meta, indent=2, sort_keys=True)
        atomic_write(path, lambda file: file.write(text.encode()))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Partition:
        """Read a partition written by :meth:`save`, checking the arrays against its checksum.

        Raises:
            ValueError: the path does not end in .json, or the files are not a consistent
                partition (wrong format, missing or altered arrays).
        """
        path = Path(path)
        if path.suffix != ".json":
            raise ValueError(f"path must end in .json, got {str(path)!r}")
        try:
            meta = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"{path}: not a partition file ({error})") from error
        if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
            raise ValueError(f"{path}: not a {_FORMAT} file")
        npz = path.with_name(str(meta["arrays"]))
        try:
            with np.load(npz, allow_pickle=False) as file:
                arrays = {name: file[name] for name in file.files}
        except (OSError, ValueError, EOFError) as error:
            raise ValueError(f"{npz}: cannot read the partition's arrays ({error})") from error
        if _digest(arrays) != meta["sha256"]:
            raise ValueError(f"{npz}: the arrays do not match the checksum in {path.name}")
        space = PiecewiseLinearSpace(arrays["knots"], arrays["lower"], arrays["upper"])
        return cls(
            space=space,
            tree=SplitTree.from_dict(meta["tree"]),
            samples=arrays["samples"],
            responses=arrays["responses"],
            features=arrays["features"],
            labels=arrays["labels"].astype(np.int64),
            variations=arrays["variations"],
            threshold=float(meta["threshold"]),
            info=dict(meta.get("info", {})),
        )

    def __repr__(self) -> str:
        return (
            f"Partition({self.num_classes} classes over {self.space.dim} knots, "
            f"{self.samples.shape[0]} simulated samples)"
        )
