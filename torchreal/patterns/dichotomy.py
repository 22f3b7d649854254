"""The top-down dichotomy (the paper's Algorithm 1): split the parameter space into classes.

:func:`dichotomy` returns a :class:`~torchreal.patterns.Dichotomy`: the pattern classes and
the simulations that designed them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from torchreal._progress import progress_bar
from torchreal.patterns.design import Dichotomy
from torchreal.patterns.partition import Partition
from torchreal.patterns.region import Region, SplitTree
from torchreal.sim._space import PiecewiseLinearSpace

__all__ = ["dichotomy", "variation"]

Simulate = Callable[[NDArray[np.float64]], NDArray[np.float64]]
FeatureMap = Callable[[NDArray[np.float64]], NDArray[np.float64]]
SplitRule = Literal["variance", "midpoint"]

# Where a region may be cut along an axis, as fractions of its width.
_CUT_FRACTIONS = np.array([0.25, 0.375, 0.5, 0.625, 0.75])


def variation(features: NDArray[np.float64]) -> float:
    r"""Variation of a region's p feature vectors (p, d): their total variance.

    .. math:: V = \frac{1}{p} \sum_{j=1}^{p} \lVert X_j - \bar X \rVert^2,

    the trace of their (biased) covariance, the paper's "variance ... as a measure of the
    variation" (Algorithm 1, step 4).
    """
    centred = features - features.mean(axis=0)
    return float(np.einsum("ij,ij->", centred, centred) / features.shape[0])


def _sse(features: NDArray[np.float64]) -> float:
    return variation(features) * features.shape[0] if features.shape[0] else 0.0


def _choose_cut(
    region: Region,
    samples: NDArray[np.float64],
    features: NDArray[np.float64],
    space: PiecewiseLinearSpace,
    rule: SplitRule,
) -> tuple[int, float]:
    """The axis and the cut that split ``region`` in two.

    ``"variance"``: among cuts at 1/4, 3/8, 1/2, 5/8 and 3/4 of the region's width on every axis,
    the one whose two sides have the smallest summed squared deviation of their samples'
    features (the largest drop in within-region variance); ties go to the lowest axis and the
    cut nearest the middle. ``"midpoint"``: halve the axis widest relative to the space.
    """
    width = region.upper - region.lower
    if rule == "midpoint":
        span = np.where(space.upper > space.lower, space.upper - space.lower, 1.0)
        axis = int(np.argmax(width / span))
        return axis, float(region.lower[axis] + 0.5 * width[axis])
    best: tuple[float, float, int, float] | None = None
    for k in np.flatnonzero(width > 0):
        for fraction in _CUT_FRACTIONS:
            cut = float(region.lower[k] + fraction * width[k])
            below = samples[:, k] < cut
            if below.sum() < 2 or (~below).sum() < 2:
                continue
            score = _sse(features[below]) + _sse(features[~below])
            key = (score, float(abs(fraction - 0.5)), int(k), cut)
            if best is None or key[:3] < best[:3]:
                best = key
    if best is None:  # too few samples on every candidate: halve the widest axis
        return _choose_cut(region, samples, features, space, "midpoint")
    return best[2], best[3]


def _fingerprint(simulate: Simulate) -> str | None:
    """The fingerprint of the structure whose bound method simulates, when it has one.

    ``functools.partial(structure.simulate, executor=client)`` counts as that method.
    """
    method = getattr(simulate, "func", simulate)
    return getattr(getattr(method, "__self__", None), "fingerprint", None)


def dichotomy(
    space: PiecewiseLinearSpace,
    simulate: Simulate,
    *,
    samples_per_region: int = 32,
    threshold: float | None = None,
    relative_threshold: float | None = None,
    max_regions: int | None = None,
    features: FeatureMap,
    split: SplitRule = "variance",
    seed: int = 0,
    progress: bool = False,
) -> Dichotomy:
    """Partition ``space`` into pattern classes by the top-down dichotomy (Algorithm 1).

    Start with the whole space as one region holding p1 = 0 samples. Each region draws p - p1
    new uniform patterns and simulates only those (the regions' new patterns in one batch),
    then measures the :func:`variation` of its p feature vectors. A region whose variation
    exceeds the threshold is split in two (see ``split``); each child keeps the samples that
    fall in it (they are reused, never simulated again) and tops up to p. The regions are
    handled until none exceeds the threshold, or ``max_regions`` is reached; when the budget
    cannot split every region that exceeds the threshold, the most varied are split first.

    Args:
        space: the parameter space.
        simulate: ``simulate(patterns (n, K)) -> responses (n, T)``, for instance
            ``station.simulate``, or ``functools.partial(station.simulate, executor=client)``
            to run each level's batch on a Dask cluster.
        samples_per_region: p, the samples that characterise a region's variation.
        threshold: absolute variation threshold, in squared feature units.
        relative_threshold: threshold as a fraction of the whole space's variation (measured
            on its first p samples). Give at most one of the two; default relative 0.05.
        max_regions: the most regions to make (bounds the cost); default unbounded.
        features: the feature map responses (n, T) -> (n, d) the variation is measured on,
            for instance :func:`torchreal.features.log_power_features`, what the classifier
            sees (a required argument: the patterns layer sits below the features).
        split: where to cut, ``"variance"`` (default) or ``"midpoint"``; see ``_choose_cut``.
        seed: seed of the uniform draws; the same seed gives the same partition.
        progress: show a progress bar of the simulations.

    Returns:
        The :class:`Dichotomy`: the :class:`Partition` (with the regions' variations and
        ``info``: settings and simulation count, all reproduced by the same seed), every
        simulated sample, response and feature vector, and the wall time
        (:attr:`Dichotomy.seconds`, not in the partition).
    """
    if samples_per_region < 4:
        raise ValueError(f"samples_per_region must be at least 4, got {samples_per_region}")
    if threshold is not None and relative_threshold is not None:
        raise ValueError("give threshold or relative_threshold, not both")
    if max_regions is not None and max_regions < 1:
        raise ValueError(f"max_regions must be at least 1, got {max_regions}")
    if split not in ("variance", "midpoint"):
        raise ValueError(f"split must be 'variance' or 'midpoint', got {split!r}")
    if relative_threshold is None and threshold is None:
        relative_threshold = 0.05
    feature_map = features
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    bar = progress_bar(progress, desc="dichotomy")

    tree = SplitTree()
    boxes = [Region(space.lower.copy(), space.upper.copy())]
    samples = np.empty((0, space.dim))
    responses: list[NDArray[np.float64]] = []
    feature_rows: list[NDArray[np.float64]] = []
    labels = np.empty(0, dtype=np.int64)
    variations: dict[int, float] = {}
    pending = [0]
    simulate_calls = 0
    # The absolute threshold; a relative one is known once the whole space is measured.
    limit = float("nan") if threshold is None else float(threshold)
    while pending:
        # Steps 2-3: top every pending region up to p samples, simulating only the new ones.
        counts = np.bincount(labels, minlength=len(boxes))
        new = [boxes[r].sample(samples_per_region - counts[r], rng) for r in pending]
        batch = np.concatenate(new)
        if batch.shape[0]:
            simulated = np.atleast_2d(simulate(batch))
            simulate_calls += 1
            responses.append(simulated)
            feature_rows.append(np.asarray(feature_map(simulated), dtype=np.float64))
            bar.update(batch.shape[0])
        samples = np.concatenate([samples, batch])
        labels = np.concatenate(
            [labels]
            + [np.full(n.shape[0], r, dtype=np.int64) for r, n in zip(pending, new, strict=True)]
        )
        all_features = np.concatenate(feature_rows)
        # Step 4: the variation of each pending region's p feature vectors.
        for r in pending:
            variations[r] = variation(all_features[labels == r])
        if np.isnan(limit):
            limit = float(relative_threshold or 0.0) * variations[0]
        # Step 6: split the regions over the threshold, the most varied first.
        over = sorted((r for r in pending if variations[r] > limit), key=lambda r: -variations[r])
        if max_regions is not None:
            over = over[: max(max_regions - len(boxes), 0)]
        pending = []
        for r in over:
            inside = labels == r
            axis, cut = _choose_cut(boxes[r], samples[inside], all_features[inside], space, split)
            left, right = boxes[r].split(axis, cut)
            child = tree.split(r, axis, cut)
            boxes[r] = left
            boxes.append(right)
            # Step 7: the samples each child already holds.
            moved = inside & (samples[:, axis] >= cut)
            labels[moved] = child
            pending += [r, child]
    bar.close()
    all_responses = np.concatenate(responses)
    info: dict[str, Any] = {
        "samples_per_region": samples_per_region,
        "relative_threshold": relative_threshold,
        "max_regions": max_regions,
        "split": split,
        "seed": seed,
        "simulations": int(samples.shape[0]),
        "simulate_calls": simulate_calls,
        "converged": all(variations[r] <= limit for r in range(len(boxes))),
        "structure": _fingerprint(simulate),
    }
    partition = Partition(
        space=space,
        tree=tree,
        variations=np.array([variations[r] for r in range(len(boxes))]),
        threshold=limit,
        info=info,
    )
    return Dichotomy(
        partition=partition,
        samples=samples,
        responses=all_responses,
        features=np.concatenate(feature_rows),
        labels=labels,
        seconds=time.perf_counter() - start,
    )
