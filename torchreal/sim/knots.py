r"""Where the free decay spends its time on the unknown's abscissa, and knots placed by it.

The unknown :math:`f(w)` is piecewise linear through its values at the knots
:math:`0 < w_1 < \dots < w_K` (and flat past :math:`w_K`). A response says something about a
segment only while the rate is in it, so a knot the decay barely reaches is barely identified.
:func:`segment_times` measures the share of time per segment from recorded rates
(``SpaceStation(sensors=RATE_SENSORS)``); :func:`quantile_knots` puts the knots at quantiles of
the rate magnitude, so that every segment gets its share of the decay.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["quantile_knots", "segment_times"]


def _magnitudes(rates: ArrayLike) -> NDArray[np.float64]:
    magnitude = np.abs(np.asarray(rates, dtype=np.float64))
    if magnitude.size == 0 or not np.isfinite(magnitude).all():
        raise ValueError("rates must be a non-empty array of finite values")
    return magnitude


def segment_times(rates: ArrayLike, knots: ArrayLike) -> NDArray[np.float64]:
    r"""Share of the time the rate magnitude spends in each segment of the knots.

    Args:
        rates: ``(..., T)`` rates over time (any unit; the knots' unit), e.g. (N, T) records.
        knots: ``(K,)`` increasing positive knots.

    Returns:
        ``(..., K + 1)`` fractions summing to 1 along the last axis: :math:`[0, w_1)`,
        :math:`[w_1, w_2)`, ..., :math:`[w_{K-1}, w_K)` and past the last knot,
        :math:`[w_K, \infty)`.

    Raises:
        ValueError: rates empty or not finite; knots not increasing and positive.
    """
    magnitude = _magnitudes(rates)
    knots = np.asarray(knots, dtype=np.float64)
    if knots.ndim != 1 or knots.size == 0 or not (knots > 0).all() or np.any(np.diff(knots) <= 0):
        raise ValueError(f"knots must be increasing and positive, received {knots.tolist()}")
    segment = np.searchsorted(knots, magnitude, side="right")  # 0 .. K
    counts = np.stack([(segment == k).sum(axis=-1) for k in range(knots.size + 1)], axis=-1)
    return counts / magnitude.shape[-1]


def quantile_knots(rates: ArrayLike, num_knots: int, *, top: float = 1.0) -> NDArray[np.float64]:
    r"""``num_knots`` knots at evenly spaced quantiles of the pooled rate magnitude.

    Knot k (1-based) sits at the quantile :math:`k\,\text{top}/K` of :math:`|w|` over every
    record and sample, so each segment below the last knot holds a share ``top / K`` of the time.
    ``top = 1`` puts the last knot at the largest rate recorded.

    Args:
        rates: ``(..., T)`` recorded rates (pooled over every axis).
        num_knots: K >= 1.
        top: quantile of the last knot, in (0, 1].

    Returns:
        ``(K,)`` increasing knots, in the rates' unit.

    Raises:
        ValueError: a bad ``num_knots`` or ``top``, or rates that do not give K distinct
            positive knots (a record that hardly moves).
    """
    if int(num_knots) != num_knots or num_knots < 1:
        raise ValueError(f"num_knots must be a positive integer, received {num_knots!r}")
    if not 0.0 < top <= 1.0:
        raise ValueError(f"top must lie in (0, 1], received {top}")
    magnitude = _magnitudes(rates).ravel()
    levels = top * np.arange(1, int(num_knots) + 1) / int(num_knots)
    knots = np.quantile(magnitude, levels)
    if not (knots > 0).all() or np.any(np.diff(knots) <= 0):
        raise ValueError(
            f"the rates give no {num_knots} distinct positive knots (quantiles {knots.tolist()})"
        )
    return knots
