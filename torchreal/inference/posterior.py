r"""The Laplace posterior of the knot values, truncated to the parameter space.

At the least-squares solution :math:`\hat\theta` with Jacobian J of the weighted residual and
noise variance :math:`s^2`, the posterior under a uniform prior on the box is approximately

.. math::
    p(\theta \mid y) \propto N(\theta;\ \hat\theta,\ s^2 (J^T J)^{-1})\ 1[\theta \in B],

a Gaussian truncated to the box B. A knot the response barely sees has a large variance there,
and the truncation turns it into a band across most of its admissible range, which is what the
data say. A bound that is active at the solution gives a one-sided band: the truncated
distribution piles against the bound, and its quantiles are finite, never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.patterns import Partition, PiecewiseLinearSpace, piecewise_linear

__all__ = ["TruncatedGaussian", "laplace_covariance", "shortest_interval"]

# Directions of J^T J weaker than this fraction of its largest eigenvalue are not seen by the
# response: they get this variance (in units of the box's width squared), which the truncation
# turns into a uniform spread over the box.
_UNSEEN = 1e-12
_UNSEEN_VARIANCE = 1e6


def laplace_covariance(
    jacobian: NDArray[np.float64], noise_variance: float, scale: NDArray[np.float64]
) -> NDArray[np.float64]:
    r""":math:`s^2 (J^T J)^{-1}` (K, K) from the Jacobian in scaled coordinates.

    Args:
        jacobian: (T, K) derivative of the weighted residual with respect to
            :math:`z = (\theta - l) / (u - l)`, the knot values scaled to the unit box.
        noise_variance: :math:`s^2`, in the weighted residual's units.
        scale: (K,) the box's widths :math:`u - l`, to return the covariance of
            :math:`\theta`.
    """
    information = jacobian.T @ jacobian
    values, vectors = np.linalg.eigh(information)
    seen = values > _UNSEEN * max(values.max(), 0.0)
    variances = np.where(seen, noise_variance / np.where(seen, values, 1.0), _UNSEEN_VARIANCE)
    covariance_z = (vectors * variances) @ vectors.T
    return covariance_z * np.outer(scale, scale)


def shortest_interval(
    samples: ArrayLike, level: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The shortest interval holding ``level`` of the samples (S, ...) along the first axis.

    Returns:
        ``(lower, upper)``, each of the samples' trailing shape.
    """
    if not 0 < level < 1:
        raise ValueError(f"level must lie in (0, 1), received {level!r}")
    ordered = np.sort(np.asarray(samples, dtype=np.float64), axis=0)
    count = ordered.shape[0]
    inside = max(int(np.ceil(level * count)), 1)
    widths = ordered[inside - 1 :] - ordered[: count - inside + 1]
    first = np.expand_dims(np.argmin(widths, axis=0), 0)
    lower = np.take_along_axis(ordered, first, axis=0)[0]
    upper = np.take_along_axis(ordered, first + inside - 1, axis=0)[0]
    return lower, upper


@dataclass(frozen=True)
class TruncatedGaussian:
    """A Gaussian over the knot values truncated to a box, represented by samples.

    Attributes:
        mean: (K,) the untruncated mean.
        covariance: (K, K) the untruncated covariance.
        lower: (K,) the box's lower corner.
        upper: (K,) its upper corner.
        samples: (S, K) draws from the truncated distribution.
    """

    mean: NDArray[np.float64]
    covariance: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    samples: NDArray[np.float64]

    @classmethod
    def draw(
        cls,
        mean: ArrayLike,
        covariance: ArrayLike,
        lower: ArrayLike,
        upper: ArrayLike,
        *,
        samples: int = 8000,
        seed: int = 0,
        max_draws: int = 2_000_000,
    ) -> TruncatedGaussian:
        """Draw ``samples`` points by rejection (the box's mass is large near its solution).

        When the box holds so little of the Gaussian's mass that ``max_draws`` draws do not
        yield enough (a mean far outside it), the accepted draws are topped up by clipping
        draws to the box, which keeps every quantity finite.
        """
        mean = np.asarray(mean, dtype=np.float64)
        covariance = np.asarray(covariance, dtype=np.float64)
        lower = np.asarray(lower, dtype=np.float64)
        upper = np.asarray(upper, dtype=np.float64)
        rng = np.random.default_rng(seed)
        values, vectors = np.linalg.eigh(0.5 * (covariance + covariance.T))
        root = vectors * np.sqrt(np.clip(values, 0.0, None))
        kept: list[NDArray[np.float64]] = []
        count = drawn = 0
        batch = max(4 * samples, 1000)
        while count < samples and drawn < max_draws:
            cloud = mean + rng.standard_normal((batch, mean.size)) @ root.T
            drawn += batch
            inside = cloud[np.all((cloud >= lower) & (cloud <= upper), axis=1)]
            kept.append(inside)
            count += inside.shape[0]
        if count < samples:
            extra = mean + rng.standard_normal((samples - count, mean.size)) @ root.T
            kept.append(np.clip(extra, lower, upper))
        return cls(mean, covariance, lower, upper, np.concatenate(kept)[:samples])

    def band(self, level: float = 0.9) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The shortest interval holding ``level`` of each knot value's marginal, ((K,), (K,)).

        The marginals are unimodal, so this is the highest-density interval: the central one
        for a knot well inside its range, and one that starts at the bound for a knot whose
        estimate sits on it.
        """
        return shortest_interval(self.samples, level)

    def class_probabilities(
        self, partition: Partition, knots: ArrayLike | PiecewiseLinearSpace | None = None
    ) -> NDArray[np.float64]:
        """(C,) the mass of each pattern class (region) under the distribution.

        Args:
            partition: the classes.
            knots: (K,) the knots the samples are values at, when they are not the
                partition's (or the space they are patterns of, for an unknown of several
                curves): each sampled curve is then evaluated at the partition's knots.
        """
        samples = self.samples
        if isinstance(knots, PiecewiseLinearSpace):
            samples = knots.resample(samples, partition.space)
        elif knots is not None:
            if partition.space.num_curves > 1:
                raise ValueError(
                    "the partition holds several curves: give the samples' space, not an array "
                    "of knots"
                )
            samples = piecewise_linear(knots, samples, partition.space.knots)
        labels = partition.classify(samples)
        counts = np.bincount(labels[labels >= 0], minlength=partition.num_classes)
        return counts / max(int(counts.sum()), 1)
