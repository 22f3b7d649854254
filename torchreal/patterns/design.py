"""The result of pattern designation: the classes and the simulations that designed them.

A :class:`Dichotomy` pairs the :class:`~torchreal.patterns.Partition` (the classes, what a
trained model keeps) with the training set the dichotomy simulated (samples, clean responses,
feature vectors, labels). It owns the cache format of that pair: the partition's JSON and an
``.npz`` of the arrays beside it, each checked against its SHA-256 on load.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal._io import array_digest, load_npz, save_npz
from torchreal.patterns.partition import Partition
from torchreal.patterns.region import Region, SplitTree
from torchreal.sim._space import PiecewiseLinearSpace

__all__ = ["Dichotomy", "scatter_matrices"]

_ARRAYS = ("samples", "responses", "features", "labels")


def scatter_matrices(
    features: NDArray[np.float64], labels: NDArray[np.int64], num_classes: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""Within- and between-class scatter of feature vectors (N, d) in classes (N,) (eqs. 1-4).

    .. math::
        S_w = \frac1N \sum_i \sum_{j \in i} (X_j - M_i)(X_j - M_i)^T, \qquad
        S_b = \sum_i \frac{N_i}{N} (M_i - M_0)(M_i - M_0)^T,

    so that :math:`S_w + S_b` is the total (biased) covariance, as in
    :func:`torchreal.nn.scatter_matrices`, which the Fisher projection fits with.

    Returns:
        ``(S_w, S_b)``, each (d, d) float64.
    """
    x = np.asarray(features, dtype=np.float64)
    counts = np.bincount(labels, minlength=num_classes).astype(np.float64)
    means = np.zeros((num_classes, x.shape[1]))
    np.add.at(means, labels, x)
    means /= np.maximum(counts, 1.0)[:, None]
    centred = x - means[labels]
    offsets = means - x.mean(axis=0)
    within = centred.T @ centred / x.shape[0]
    between = (offsets * (counts / x.shape[0])[:, None]).T @ offsets
    return within, between


@dataclass(frozen=True, eq=False)
class Dichotomy:
    """What the dichotomy made: the pattern classes and the simulations behind them.

    The classes are :attr:`partition` (what a trained model keeps); the rest is the training
    set. The partition's names (``regions``, ``classify``, ``space``, ...) are available here
    too, so a dichotomy can stand wherever the classes are asked for.

    Attributes:
        partition: the pattern classes.
        samples: (N, K) every pattern the dichotomy simulated.
        responses: (N, T) their clean responses.
        features: (N, d) the feature vectors the variation was measured on.
        labels: (N,) int64 region of each sample.
        seconds: the dichotomy's wall time, s (None when unknown). Kept out of the partition
            (its ``info`` holds only what the same seed reproduces), so two identical runs
            write byte-identical ``partition.json`` files; :meth:`save` keeps it in the
            ``.npz`` beside, outside its checksum.
    """

    partition: Partition
    samples: NDArray[np.float64]
    responses: NDArray[np.float64]
    features: NDArray[np.float64]
    labels: NDArray[np.int64]
    seconds: float | None = None

    def __post_init__(self) -> None:
        n, k = self.samples.shape[0], self.partition.space.dim
        shapes = {
            "samples": (self.samples.shape, (n, k)),
            "responses": (self.responses.shape[:1], (n,)),
            "features": (self.features.shape[:1], (n,)),
            "labels": (self.labels.shape, (n,)),
        }
        for name, (received, expected) in shapes.items():
            if received != expected:
                raise ValueError(f"{name} must have {expected} rows, received shape {received}")
        if n and (self.labels.min() < 0 or self.labels.max() >= self.partition.num_classes):
            raise ValueError(f"labels must lie in [0, {self.partition.num_classes})")

    # -- the classes ------------------------------------------------------------------------------

    @property
    def space(self) -> PiecewiseLinearSpace:
        """The parameter space (the partition's)."""
        return self.partition.space

    @property
    def tree(self) -> SplitTree:
        """The split tree (the partition's)."""
        return self.partition.tree

    @property
    def regions(self) -> list[Region]:
        """The R regions (the partition's)."""
        return self.partition.regions

    @property
    def num_classes(self) -> int:
        """R, the number of regions."""
        return self.partition.num_classes

    @property
    def variations(self) -> NDArray[np.float64]:
        """(R,) each region's variation."""
        return self.partition.variations

    @property
    def threshold(self) -> float:
        """The absolute variation threshold used."""
        return self.partition.threshold

    @property
    def info(self) -> dict[str, Any]:
        """Settings and statistics of the run."""
        return self.partition.info

    def classify(self, theta: ArrayLike) -> NDArray[np.int64]:
        """Class of each pattern (N, K) -> (N,) int64, -1 outside the space."""
        return self.partition.classify(theta)

    # -- scatter (eqs. 1-4) -----------------------------------------------------------------------

    @property
    def within_class_scatter(self) -> NDArray[np.float64]:
        r"""(d, d) :math:`S_w` of the feature vectors (eq. 1; see :func:`scatter_matrices`)."""
        return scatter_matrices(self.features, self.labels, self.num_classes)[0]

    @property
    def between_class_scatter(self) -> NDArray[np.float64]:
        r"""(d, d) :math:`S_b` of the feature vectors (eq. 2; see :func:`scatter_matrices`)."""
        return scatter_matrices(self.features, self.labels, self.num_classes)[1]

    # -- files ------------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the partition to ``path`` (.json) and the arrays beside it (.npz).

        The arrays go first, each file atomically; the .npz holds the SHA-256 of its arrays and
        of the partition's text, so :meth:`load` never pairs a partition with other arrays.
        """
        path = Path(path)
        if path.suffix != ".json":
            raise ValueError(f"path must end in .json, got {str(path)!r}")
        text = self.partition.to_json()
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        timing = {} if self.seconds is None else {"seconds": np.array(float(self.seconds))}
        save_npz(
            path.with_suffix(".npz"),
            sha256=np.array(array_digest(arrays)),
            partition_sha256=np.array(hashlib.sha256(text.encode()).hexdigest()),
            **arrays,
            **timing,
        )
        return self.partition.save(path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Dichotomy:
        """Read what :meth:`save` wrote, checking both files against their checksums.

        Raises:
            FileNotFoundError: a file is missing.
            ValueError: a file is damaged, altered, or belongs to another partition.
        """
        path = Path(path)
        partition = Partition.load(path)
        text = path.read_text(encoding="utf-8")
        npz = path.with_suffix(".npz")
        try:
            file = load_npz(npz)
            arrays = {name: file[name] for name in _ARRAYS}
            digest, paired = str(file["sha256"]), str(file["partition_sha256"])
            seconds = float(file["seconds"]) if "seconds" in file else None
        except FileNotFoundError:
            raise
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            raise ValueError(f"{npz}: cannot read the dichotomy's arrays ({error})") from None
        if array_digest(arrays) != digest:
            raise ValueError(f"{npz}: the arrays do not match their SHA-256 (altered or damaged)")
        if hashlib.sha256(text.encode()).hexdigest() != paired:
            raise ValueError(f"{npz}: the arrays belong to another partition than {path.name}")
        return cls(
            partition=partition,
            samples=arrays["samples"],
            responses=arrays["responses"],
            features=arrays["features"],
            labels=arrays["labels"].astype(np.int64),
            seconds=seconds,
        )

    def __repr__(self) -> str:
        return (
            f"Dichotomy({self.num_classes} classes over {self.space.dim} knots, "
            f"{self.samples.shape[0]} simulated samples)"
        )
