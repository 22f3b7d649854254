"""Test patterns: uniform draws from the space, and smooth curves outside the assumed form."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from torchreal.patterns import PiecewiseLinearSpace
from torchreal.patterns.design import Dichotomy
from torchreal.patterns.partition import Partition

__all__ = ["CentrePatterns", "PatternSet", "RandomPatterns", "SmoothCurves"]


@dataclass(frozen=True)
class PatternSet:
    """Patterns to simulate, and the knot values that label them.

    Attributes:
        patterns: (N, K_sim) values at the simulating structure's knots.
        label_patterns: (N, K) values at the partition's knots (the same array when the
            structure and the partition share knots).
    """

    patterns: NDArray[np.float64]
    label_patterns: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.patterns.shape[0])


def RandomPatterns(space: PiecewiseLinearSpace, n: int, seed: int = 0) -> PatternSet:  # noqa: N802
    """``n`` patterns drawn uniformly from ``space`` with ``seed``: the paper's random test set."""
    patterns = space.sample(n, np.random.default_rng(seed))
    return PatternSet(patterns, patterns)


def CentrePatterns(  # noqa: N802
    partition: Partition | Dichotomy, n: int, seed: int = 0, spread: float = 0.2
) -> PatternSet:
    """``n`` patterns near the class centres, cycling through the R classes.

    Pattern i is drawn uniformly from the box of relative size ``spread`` around the centre of
    region ``i % R``.

    Cases near the class boundaries are ambiguous by construction; these are not, so they
    measure the classifier apart from that ambiguity (report them beside uniform draws).
    """
    if not 0 < spread <= 1:
        raise ValueError(f"spread must be in (0, 1], got {spread}")
    rng = np.random.default_rng(seed)
    regions = partition.regions
    rows = []
    for i in range(int(n)):
        region = regions[i % len(regions)]
        offset = (rng.random(partition.space.dim) - 0.5) * spread
        rows.append(region.centre + offset * (region.upper - region.lower))
    patterns = np.array(rows).reshape(int(n), partition.space.dim)
    return PatternSet(patterns, patterns)


def SmoothCurves(  # noqa: N802
    fine: PiecewiseLinearSpace,
    coarse: PiecewiseLinearSpace,
    n: int,
    seed: int = 0,
    harmonics: int = 3,
) -> PatternSet:
    r"""``n`` smooth curves inside the bounds, not of the piecewise-linear form assumed.

    The paper's "different parameter function approximations" test set. Each curve runs between
    the bounds as a smooth fraction of the way up,

    .. math::
        f(x) = l(x) + (u(x) - l(x))\, \sigma\Big(a_0 + \sum_{k=1}^{H} a_k \cos(k \pi x / x_K)
        + b_k \sin(k \pi x / x_K)\Big),

    with :math:`\sigma` the logistic function and :math:`a, b \sim N(0, 1)`: smooth, inside the
    bounds everywhere, and curved between the knots. It is simulated through its values on the
    ``fine`` knot grid (a structure built with those knots) and labelled by its values at the
    ``coarse`` knots, which must be among the fine ones. An unknown of several curves draws
    each curve so, on its own grid.

    Args:
        fine: the space on the fine grid (``SpaceStation(knots=fine).parameter_space``).
        coarse: the space the partition is over.
        n: number of curves.
        seed: seed of the random coefficients.
        harmonics: H, the number of cosine and sine terms.
    """
    if fine.num_curves != coarse.num_curves:
        raise ValueError(
            f"the fine space holds {fine.num_curves} curves and the coarse {coarse.num_curves}"
        )
    rng = np.random.default_rng(seed)
    parts, columns = [], []
    # One curve after the other, each with its own coefficients (drawn in this order).
    for f, c in zip(fine.segments, coarse.segments, strict=True):
        fine_knots, coarse_knots = fine.knots[f], coarse.knots[c]
        # The fine knot nearest each coarse one: a grid value an ulp below a knot is that knot.
        where = np.abs(fine_knots[None, :] - coarse_knots[:, None]).argmin(axis=1)
        if not np.allclose(fine_knots[where], coarse_knots, rtol=1e-9, atol=0):
            raise ValueError(
                f"the coarse knots {coarse_knots} must all be on the fine grid {fine_knots}"
            )
        lower, upper = fine.lower[f], fine.upper[f]
        same = np.allclose(lower[where], coarse.lower[c])
        if not (same and np.allclose(upper[where], coarse.upper[c])):
            raise ValueError(
                "the fine and coarse spaces must have the same bounds at the coarse knots"
            )
        u = fine_knots / fine_knots[-1]
        k = np.arange(1, harmonics + 1)
        a0 = rng.standard_normal((n, 1))
        a, b = rng.standard_normal((2, n, harmonics))
        g = a0 + a @ np.cos(np.pi * k[:, None] * u) + b @ np.sin(np.pi * k[:, None] * u)
        parts.append(lower + (upper - lower) / (1 + np.exp(-g)))
        columns.append(f.start + where)
    patterns = np.concatenate(parts, axis=1)
    where = np.concatenate(columns)
    return PatternSet(patterns, patterns[:, where])
