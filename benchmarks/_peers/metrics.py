r"""Metrics of probabilistic classifiers: calibration and the smallest credible set of classes.

With :math:`\hat p_i = \max_c p_{ic}` the confidence of record i, :math:`\hat y_i` its class and
equal-width bins :math:`B_b = ((b-1)/M, b/M]` of the confidence (the first bin closed at 0),
the expected calibration error is

.. math::
    \mathrm{ECE} = \sum_{b=1}^{M} \frac{|B_b|}{N}
    \left| \frac{1}{|B_b|}\sum_{i \in B_b} 1[\hat y_i = y_i]
    - \frac{1}{|B_b|}\sum_{i \in B_b} \hat p_i \right|.

The smallest set of classes holding ``level`` of the probability takes the classes in order of
decreasing probability until their sum reaches ``level``; its size and whether it holds the
true class measure how sharp and how honest the probabilities are together.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["expected_calibration_error", "reliability_bins", "smallest_sets"]

# Sums of float probabilities reach 0.9 only to rounding: count 0.9 - 1e-9 as reaching it.
_SUM_TOLERANCE = 1e-9


def _check(probabilities: ArrayLike, labels: ArrayLike) -> tuple[NDArray, NDArray]:
    p = np.asarray(probabilities, dtype=np.float64)
    y = np.asarray(labels)
    if p.ndim != 2:
        raise ValueError(f"probabilities must be (N, C), received shape {p.shape}")
    if y.shape != (p.shape[0],):
        raise ValueError(f"labels must be ({p.shape[0]},), received shape {y.shape}")
    if y.size and (y.min() < 0 or y.max() >= p.shape[1]):
        raise ValueError(f"labels must lie in [0, {p.shape[1]}), received {y.min()}..{y.max()}")
    return p, y.astype(np.int64)


def reliability_bins(
    probabilities: ArrayLike, labels: ArrayLike, num_bins: int = 10
) -> dict[str, NDArray]:
    """Per confidence bin: the record count, mean confidence and accuracy.

    Args:
        probabilities: (N, C) class probabilities of N records.
        labels: (N,) the true classes.
        num_bins: M equal-width bins of the confidence over [0, 1].

    Returns:
        ``{"edges": (M + 1,), "count": (M,), "confidence": (M,), "accuracy": (M,)}``; an
        empty bin has NaN confidence and accuracy.
    """
    p, y = _check(probabilities, labels)
    confidence = p.max(axis=1)
    correct = (p.argmax(axis=1) == y).astype(np.float64)
    edges = np.linspace(0.0, 1.0, num_bins + 1)
    # Bin b holds (edges[b], edges[b+1]]; a confidence of exactly 0 goes to the first bin.
    index = np.clip(np.searchsorted(edges, confidence, side="left") - 1, 0, num_bins - 1)
    count = np.bincount(index, minlength=num_bins).astype(np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_confidence = np.bincount(index, confidence, minlength=num_bins) / count
        accuracy = np.bincount(index, correct, minlength=num_bins) / count
    return {"edges": edges, "count": count, "confidence": mean_confidence, "accuracy": accuracy}


def expected_calibration_error(
    probabilities: ArrayLike, labels: ArrayLike, num_bins: int = 10
) -> float:
    """ECE over ``num_bins`` equal-width confidence bins (the module docstring's equation)."""
    bins = reliability_bins(probabilities, labels, num_bins)
    total = int(bins["count"].sum())
    if total == 0:
        raise ValueError("expected_calibration_error needs at least one record")
    full = bins["count"] > 0
    gaps = np.abs(bins["accuracy"][full] - bins["confidence"][full])
    return float(np.sum(bins["count"][full] * gaps) / total)


def smallest_sets(
    probabilities: ArrayLike, labels: ArrayLike, level: float = 0.9
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """The smallest set of classes holding ``level`` of each record's probability.

    Ties between equal probabilities are broken by class index (the lower first).

    Returns:
        ``(size (N,), hit (N,))``: the set's size and whether it holds the true class.
    """
    if not 0 < level <= 1:
        raise ValueError(f"level must lie in (0, 1], received {level!r}")
    p, y = _check(probabilities, labels)
    order = np.argsort(-p, axis=1, kind="stable")
    cumulative = np.cumsum(np.take_along_axis(p, order, axis=1), axis=1)
    reached = cumulative >= level - _SUM_TOLERANCE
    # Probabilities that do not sum to level (all zero, say) give the set of every class.
    size = np.where(reached.any(axis=1), reached.argmax(axis=1) + 1, p.shape[1])
    rank = np.argmax(order == y[:, None], axis=1)
    return size.astype(np.int64), rank < size
