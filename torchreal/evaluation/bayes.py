r"""The Bayes classifier of the pattern classes: a linearised estimate and a sampled reference.

Under white noise of std :math:`\sigma` and a uniform prior on the space, the posterior of the
knot values given a record :math:`y` is

.. math::

    p(\theta \mid y) \propto \exp\left(-\frac{\lVert y - x(\theta) \rVert^2}{2 \sigma^2}\right)
    \mathbb{1}[\theta \in \Theta],

and the Bayes decision is the class holding most of its mass: no classifier of the raw record
is right more often. :func:`linearized_bayes_accuracy` estimates how often that decision is
right with the response linearised about each test pattern (the posterior then is a truncated
Gaussian, cheap to sample); :func:`sampled_bayes_check` takes the posterior above as it is,
by self-normalised importance sampling with the simulator itself, on the same records as the
linearised decision, so the two can be compared record by record.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from torchreal.patterns.design import Dichotomy
from torchreal.patterns.partition import Partition

__all__ = [
    "BayesCheck",
    "linearized_bayes_accuracy",
    "linearized_bayes_correct",
    "sampled_bayes_check",
]

Simulate = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def _jacobian(
    simulate: Simulate, partition: Partition | Dichotomy, theta: NDArray, base: NDArray, step: float
) -> NDArray[np.float64]:
    """(N, T, K) one-sided finite differences of the response, stepping inward at a bound."""
    space = partition.space
    jacobian = np.empty(base.shape + (space.dim,))
    for k in range(space.dim):
        h = step * (space.upper[k] - space.lower[k])
        sign = np.where(theta[:, k] + h <= space.upper[k], 1.0, -1.0)
        moved = theta.copy()
        moved[:, k] += sign * h
        jacobian[..., k] = (simulate(moved) - base) / (sign * h)[:, None]
    return jacobian


def _linearized_votes(
    partition: Partition | Dichotomy,
    centre: NDArray,
    root: NDArray,
    samples: int,
    rng: np.random.Generator,
) -> NDArray[np.int64] | None:
    """Class votes of ``samples`` draws of N(centre, root root^T) that fall inside the space."""
    space = partition.space
    cloud = centre + rng.standard_normal((samples, space.dim)) @ root.T
    cloud = cloud[space.contains(cloud)]
    if cloud.shape[0] == 0:
        return None
    return np.bincount(partition.classify(cloud), minlength=partition.num_classes)


def linearized_bayes_correct(
    simulate: Simulate,
    partition: Partition | Dichotomy,
    patterns: NDArray[np.float64],
    stds: Sequence[float],
    *,
    draws: int = 20,
    samples: int = 4000,
    step: float = 1e-3,
    seed: int | np.random.SeedSequence = 0,
    responses: NDArray[np.float64] | None = None,
) -> NDArray[np.bool_]:
    """(S, N, draws) whether the linearised Bayes decision is right, per std, pattern and draw.

    The draws of :func:`linearized_bayes_accuracy`, which is their mean per std; a std of 0
    gives all True (the response identifies the pattern). A draw whose posterior cloud misses
    the space counts as wrong.
    """
    space = partition.space
    theta = np.atleast_2d(np.asarray(patterns, dtype=np.float64))
    truth = partition.classify(theta)
    base = simulate(theta) if responses is None else np.asarray(responses, dtype=np.float64)
    jacobian = _jacobian(simulate, partition, theta, base, step)
    rng = np.random.default_rng(seed)
    correct = np.zeros((len(stds), theta.shape[0], draws), dtype=bool)
    for s, std in enumerate(stds):
        if std == 0:
            correct[s] = True
            continue
        for n in range(theta.shape[0]):
            information = jacobian[n].T @ jacobian[n]
            root = np.linalg.cholesky(std**2 * np.linalg.inv(information))
            for d in range(draws):
                centre = theta[n] + root @ rng.standard_normal(space.dim)
                votes = _linearized_votes(partition, centre, root, samples, rng)
                correct[s, n, d] = votes is not None and int(np.argmax(votes)) == truth[n]
    return correct


def linearized_bayes_accuracy(
    simulate: Simulate,
    partition: Partition | Dichotomy,
    patterns: NDArray[np.float64],
    stds: Sequence[float],
    *,
    draws: int = 20,
    samples: int = 4000,
    step: float = 1e-3,
    seed: int | np.random.SeedSequence = 0,
    responses: NDArray[np.float64] | None = None,
) -> list[float]:
    r"""Accuracy of the Bayes classifier of the pattern classes, the response linearised.

    For a test pattern :math:`\theta^*` the response is linearised,
    :math:`x(\theta) \approx x(\theta^*) + J (\theta - \theta^*)` (J by one-sided finite
    differences, ``step`` of the space's width), so that under white noise of std
    :math:`\sigma` and the uniform prior the posterior of the knot values is the Gaussian
    :math:`N(\hat\theta, \sigma^2 (J^T J)^{-1})` truncated to the space, with
    :math:`\hat\theta - \theta^* \sim N(0, \sigma^2 (J^T J)^{-1})`. The Bayes decision is
    the class holding most posterior mass (``samples`` draws); the accuracy is averaged over
    ``draws`` noise draws per pattern. An estimate of the best any classifier of these
    responses could do, as far as the response is linear over the posterior's width
    (:func:`sampled_bayes_check` checks that).

    Args:
        simulate: responses (n, T) of patterns (n, K).
        partition: the pattern classes.
        patterns: (N, K) test patterns inside the space.
        stds: white-noise standard deviations; 0 gives 1.0 (the response identifies the pattern).
        draws: noise draws per test pattern.
        samples: posterior samples per draw.
        step: finite-difference step as a fraction of each knot's range.
        seed: seed (or :class:`numpy.random.SeedSequence`) of the draws.
        responses: (N, T) the patterns' responses if already simulated.

    Returns:
        One accuracy per std.
    """
    correct = linearized_bayes_correct(
        simulate,
        partition,
        patterns,
        stds,
        draws=draws,
        samples=samples,
        step=step,
        seed=seed,
        responses=responses,
    )
    return [float(c.mean()) for c in correct]


@dataclass(frozen=True)
class BayesCheck:
    r"""One test pattern's records, decided by the linearised and by the sampled posterior.

    Attributes:
        truth: the pattern's class.
        std: the noise std.
        linearized: (D,) the class of most linearised posterior mass, per record (-1: none).
        sampled: (D,) the class of most importance-sampled posterior mass, per record.
        linearized_mass: (D, C) the linearised posterior's class masses.
        sampled_mass: (D, C) the sampled posterior's class masses.
        effective_samples: (D,) Kish's effective sample size of the importance weights.
        nonlinearity: median over the proposal's samples of the response's departure from its
            linearisation in log-likelihood units, :math:`\lVert x(\theta) - x(\theta^*) -
            J(\theta - \theta^*) \rVert^2 / 2\sigma^2`: far below 1, the linearised posterior is
            the exact one.
        simulations: simulations used.
    """

    truth: int
    std: float
    linearized: NDArray[np.int64]
    sampled: NDArray[np.int64]
    linearized_mass: NDArray[np.float64]
    sampled_mass: NDArray[np.float64]
    effective_samples: NDArray[np.float64]
    nonlinearity: float
    simulations: int


def _log_proposal(
    points: NDArray, centre: NDArray, covariance: NDArray, scales: NDArray
) -> NDArray:
    """Log density (up to one constant) of the equal mixture of N(centre, s^2 covariance)."""
    inverse = np.linalg.inv(covariance)
    distance = np.einsum("ni,ij,nj->n", points - centre, inverse, points - centre)
    dim = centre.shape[0]
    terms = -0.5 * distance[:, None] / scales**2 - dim * np.log(scales)
    peak = terms.max(axis=1, keepdims=True)
    return (peak + np.log(np.exp(terms - peak).mean(axis=1, keepdims=True)))[:, 0]


def sampled_bayes_check(
    simulate: Simulate,
    partition: Partition | Dichotomy,
    pattern: NDArray[np.float64],
    std: float,
    *,
    draws: int = 20,
    records: NDArray[np.float64] | None = None,
    samples: int = 1024,
    scales: Sequence[float] = (1.5, 3.0),
    linearized_samples: int = 4000,
    step: float = 1e-3,
    rng: np.random.Generator | None = None,
) -> BayesCheck:
    r"""The Bayes decision on ``draws`` noisy records of one pattern, sampled and linearised.

    The records are :math:`y_d = x(\theta^*) + \sigma \varepsilon_d`. The reference posterior
    is the exact one of the module docstring, by self-normalised importance sampling: the
    proposal is an equal mixture of :math:`N(\theta^*, s^2 \sigma^2 (J^T J)^{-1})` over
    ``scales``, restricted to the space; its ``samples`` draws are simulated once and weighed
    for every record by :math:`\exp(-\lVert y_d - x(\theta_i) \rVert^2 / 2\sigma^2) /
    q(\theta_i)`. The linearised decision on the same record takes
    :math:`\hat\theta = \theta^* + (J^T J)^{-1} J^T (y_d - x(\theta^*))`, as
    :func:`linearized_bayes_accuracy` does in distribution.

    Args:
        simulate: responses (n, T) of patterns (n, K).
        partition: the pattern classes.
        pattern: (K,) the true knot values, inside the space.
        std: the white noise's std (> 0).
        draws: noisy records to draw.
        records: (D, T) the noisy records themselves instead (then ``draws`` is D).
        samples: proposal draws (simulations).
        scales: the proposal's widths in posterior standard deviations.
        linearized_samples: draws of each linearised posterior.
        step: finite-difference step as a fraction of each knot's range.
        rng: random generator of the noise and of both posteriors' draws.

    Returns:
        A :class:`BayesCheck`.

    Raises:
        ValueError: ``std`` is not positive or ``pattern`` lies outside the space.
    """
    if not std > 0:
        raise ValueError(f"std must be positive, received {std}")
    space = partition.space
    theta = np.asarray(pattern, dtype=np.float64).reshape(1, space.dim)
    if not space.contains(theta).all():
        raise ValueError(f"pattern must lie inside the space, received {theta[0].tolist()}")
    rng = np.random.default_rng() if rng is None else rng
    truth = int(partition.classify(theta)[0])
    base = simulate(theta)
    jacobian = _jacobian(simulate, partition, theta, base, step)[0]  # (T, K)
    base = base[0]
    information = jacobian.T @ jacobian
    covariance = std**2 * np.linalg.inv(information)
    root = np.linalg.cholesky(covariance)
    widths = np.asarray(scales, dtype=np.float64)

    cloud = np.empty((0, space.dim))
    while cloud.shape[0] < samples:  # the mixture restricted to the space, by rejection
        pick = widths[rng.integers(len(widths), size=samples)]
        more = theta + pick[:, None] * (rng.standard_normal((samples, space.dim)) @ root.T)
        cloud = np.concatenate([cloud, more[space.contains(more)]])
    cloud = cloud[:samples]
    responses = simulate(cloud)  # (S, T)
    log_q = _log_proposal(cloud, theta[0], covariance, widths)
    classes = partition.classify(cloud)
    linear = base + (cloud - theta) @ jacobian.T
    nonlinearity = float(np.median(np.sum((responses - linear) ** 2, axis=1)) / (2.0 * std**2))

    if records is None:
        records = base + std * rng.standard_normal((draws, base.shape[0]))
    records = np.atleast_2d(np.asarray(records, dtype=np.float64))
    if records.shape[1:] != base.shape:
        raise ValueError(
            f"records must be (D, {base.shape[0]}) like the response, received {records.shape}"
        )
    draws = records.shape[0]
    num_classes = partition.num_classes
    sampled_mass = np.zeros((draws, num_classes))
    linearized_mass = np.zeros((draws, num_classes))
    effective = np.zeros(draws)
    gain = np.linalg.solve(information, jacobian.T)  # (K, T)
    squares = np.einsum("st,st->s", responses, responses)
    for d, record in enumerate(records):
        log_w = -(squares - 2.0 * responses @ record) / (2.0 * std**2) - log_q
        w = np.exp(log_w - log_w.max())
        w /= w.sum()
        effective[d] = 1.0 / np.sum(w**2)
        sampled_mass[d] = np.bincount(classes, weights=w, minlength=num_classes)
        centre = theta[0] + gain @ (record - base)
        votes = _linearized_votes(partition, centre, root, linearized_samples, rng)
        if votes is not None:
            linearized_mass[d] = votes / votes.sum()
    linearized = np.where(linearized_mass.sum(axis=1) > 0, linearized_mass.argmax(axis=1), -1)
    return BayesCheck(
        truth=truth,
        std=float(std),
        linearized=linearized.astype(np.int64),
        sampled=sampled_mass.argmax(axis=1).astype(np.int64),
        linearized_mass=linearized_mass,
        sampled_mass=sampled_mass,
        effective_samples=effective,
        nonlinearity=nonlinearity,
        simulations=int(1 + space.dim + samples),
    )
