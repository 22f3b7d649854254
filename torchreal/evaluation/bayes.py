r"""The Bayes classifier of the pattern classes: a linearised estimate and a sampled reference.

Under white noise of std :math:`\sigma` and a uniform prior on the space, the posterior of the
knot values given a record :math:`y` is

.. math::

    p(\theta \mid y) \propto \exp\left(-\frac{\lVert y - x(\theta) \rVert^2}{2 \sigma^2}\right)
    \mathbb{1}[\theta \in \Theta],

and the Bayes decision is the class holding most of its mass: no classifier of the raw record
is right more often. :func:`linearized_bayes_accuracy` estimates how often that decision is
right with the response linearised about each test pattern (the posterior then is a Gaussian
truncated to the space, cheap to sample; its class masses are those of its part inside the
space, renormalised); :func:`sampled_bayes_check` takes the posterior above as it is,
by self-normalised importance sampling with the simulator itself, on the same records as the
linearised decision, so the two can be compared record by record.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypedDict, Unpack

import numpy as np
from numpy.typing import NDArray

from torchreal.patterns import PiecewiseLinearSpace
from torchreal.patterns.design import Dichotomy
from torchreal.patterns.partition import Partition

__all__ = [
    "BayesCheck",
    "linearized_bayes_accuracy",
    "linearized_bayes_correct",
    "sampled_bayes_check",
]

Simulate = Callable[[NDArray[np.float64]], NDArray[np.float64]]

# The truncated posterior's proposal: Gaussians at these multiples of its width, and this share
# of uniform draws in the box, which bounds every weight by the box's volume over the share.
_PROPOSAL_WIDTHS = (1.0, 2.0)
_UNIFORM_SHARE = 0.1
_CLOUD_POINTS = 1 << 18  # posterior draws held at once


def _jacobian(
    simulate: Simulate, partition: Partition | Dichotomy, theta: NDArray, base: NDArray, step: float
) -> NDArray[np.float64]:
    """(N, T, K) one-sided finite differences of the response, stepping inward at a bound.

    A knot of zero width (fixed at its bound) has a zero column: nothing moves it.
    """
    space = partition.space
    jacobian = np.zeros(base.shape + (space.dim,))
    for k in range(space.dim):
        h = step * (space.upper[k] - space.lower[k])
        if h == 0:
            continue
        sign = np.where(theta[:, k] + h <= space.upper[k], 1.0, -1.0)
        moved = theta.copy()
        moved[:, k] += sign * h
        jacobian[..., k] = (simulate(moved) - base) / (sign * h)[:, None]
    return jacobian


def _box_precision(space: PiecewiseLinearSpace) -> NDArray[np.float64]:
    """(K, K) precision of the Gaussian with the box's uniform variance, width^2 / 12, per knot."""
    width = space.upper - space.lower
    return np.diag(12.0 / np.where(width > 0, width, 1.0) ** 2)


def _truncated_class_masses(
    partition: Partition | Dichotomy,
    anchor: NDArray,
    precision: NDArray,
    scores: NDArray,
    samples: int,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    r"""(D, C) class masses of D Gaussian posteriors truncated to the space, by importance sampling.

    Posterior d is :math:`p_d(\theta) \propto \exp(-\tfrac12 \delta^T P \delta + \delta^T
    b_d) \, \mathbb{1}[\theta \in \Theta]`, :math:`\delta = \theta - \theta^*` (``anchor``
    (K,), ``precision`` (K, K), ``scores`` (D, K)); P may be singular (a knot the response does
    not see). The proposal is the same Gaussian with the box's uniform prior replaced by the
    Gaussian of its mean and variance, :math:`P' = P + \mathrm{diag}(12 / w^2)`, at each of
    ``_PROPOSAL_WIDTHS``, with ``_UNIFORM_SHARE`` of uniform draws in the box: the posterior
    itself where that lies well inside the box, never much wider than the box where it does
    not. Draws outside the box weigh nothing and those inside are self-normalised, so the
    masses are those of the posterior renormalised by its mass in the box.
    """
    num = scores.shape[0]
    chunk = max(1, _CLOUD_POINTS // samples)
    if num > chunk:  # a few megabytes of draws at a time
        return np.concatenate(
            [
                _truncated_class_masses(partition, anchor, precision, part, samples, rng)
                for part in np.split(scores, range(chunk, num, chunk))
            ]
        )
    space = partition.space
    num_classes = partition.num_classes
    # A knot of zero width is fixed at its bound: the posterior is conditioned on it there, and
    # the draws, the proposal and the densities live on the free knots alone.
    free = space.upper > space.lower
    if not free.any():
        pinned = partition.classify(space.lower[None, :])
        return np.tile(np.eye(num_classes)[pinned], (num, 1))
    lower, upper = space.lower[free], space.upper[free]
    pinned_offset = (space.lower - anchor)[~free]
    scores = scores[:, free] - pinned_offset @ precision[~free][:, free]
    precision, anchor = precision[free][:, free], anchor[free]
    dim = int(free.sum())
    box = np.diag(12.0 / (upper - lower) ** 2)
    proposal = precision + box
    factor = np.linalg.cholesky(proposal)  # P' = L L^T, so L^-T z ~ N(0, P'^-1)
    pull = box @ (0.5 * (lower + upper) - anchor)
    centres = anchor + np.linalg.solve(proposal, (scores + pull).T).T  # (D, F)
    widths = np.array(_PROPOSAL_WIDTHS)
    gaussian = rng.random((num, samples)) >= _UNIFORM_SHARE
    pick = widths[rng.integers(len(widths), size=(num, samples))]
    normal = np.linalg.solve(factor.T, rng.standard_normal((dim, num * samples))).T
    cloud = np.where(
        gaussian[..., None],
        centres[:, None, :] + pick[..., None] * normal.reshape(num, samples, dim),
        rng.uniform(lower, upper, size=(num, samples, dim)),
    )
    whole = np.broadcast_to(space.lower, (num * samples, space.dim)).copy()
    whole[:, free] = cloud.reshape(-1, dim)
    classes = partition.classify(whole).reshape(num, samples)  # -1: outside
    offset = cloud - anchor
    log_target = np.sum(offset * (scores[:, None, :] - 0.5 * offset @ precision), axis=-1)
    away = cloud - centres[:, None, :]
    distance = np.sum(away * (away @ proposal), axis=-1)
    log_normal = (
        -0.5 * distance[..., None] / widths**2
        - dim * np.log(widths)
        + np.sum(np.log(np.diag(factor)))
        - 0.5 * dim * np.log(2.0 * np.pi)
    )
    log_q = np.logaddexp(
        np.log1p(-_UNIFORM_SHARE) + np.logaddexp.reduce(log_normal, axis=-1) - np.log(len(widths)),
        np.log(_UNIFORM_SHARE) - np.sum(np.log(upper - lower)),
    )
    log_w = np.where(classes >= 0, log_target - log_q, -np.inf)
    w = np.exp(log_w - log_w.max(axis=1, keepdims=True))
    rows = np.arange(num)[:, None] * num_classes + np.maximum(classes, 0)
    masses = np.bincount(rows.ravel(), weights=w.ravel(), minlength=num * num_classes)
    masses = masses.reshape(num, num_classes)
    return masses / masses.sum(axis=1, keepdims=True)


class LinearizedOptions(TypedDict, total=False):
    """The keyword options of the linearised Bayes estimate, with their defaults.

    Attributes:
        draws: noise draws per test pattern (20).
        samples: posterior samples per draw (4000).
        step: finite-difference step as a fraction of each knot's range (1e-3).
        seed: seed (or :class:`numpy.random.SeedSequence`) of the draws (0).
        responses: (N, T) the patterns' responses if already simulated (None: simulated).
        records: per std, (N, D, T) the noisy records themselves, to decide exactly the records
            another method saw (then ``draws`` is D; None: drawn).
    """

    draws: int
    samples: int
    step: float
    seed: int | np.random.SeedSequence
    responses: NDArray[np.float64] | None
    records: Sequence[NDArray[np.floating]] | None


def linearized_bayes_correct(
    simulate: Simulate,
    partition: Partition | Dichotomy,
    patterns: NDArray[np.float64],
    stds: Sequence[float],
    **options: Unpack[LinearizedOptions],
) -> NDArray[np.bool_]:
    r"""(S, N, draws) whether the linearised Bayes decision is right, per std, pattern and draw.

    The draws of :func:`linearized_bayes_accuracy`, which is their mean per std; a std of 0
    gives all True (the response identifies the pattern). Each draw's decision is the class of
    most posterior mass in the space, the posterior truncated to the box and renormalised by
    its mass there, so a posterior that spills out of the box (a knot the response barely
    sees) still decides, by its part inside.

    Args:
        simulate: responses (n, T) of patterns (n, K).
        partition: the pattern classes.
        patterns: (N, K) test patterns inside the space.
        stds: white-noise standard deviations.
        **options: ``draws``, ``samples``, ``step``, ``seed``, ``responses``, ``records``
            (:class:`LinearizedOptions`).

    Returns:
        (S, N, draws) booleans.

    Raises:
        ValueError: ``records`` of another count or shape than the stds and patterns.
    """
    unknown = sorted(set(options) - LinearizedOptions.__optional_keys__)
    if unknown:
        raise TypeError(
            f"unexpected keyword arguments {unknown}, expected some of "
            f"{sorted(LinearizedOptions.__optional_keys__)}"
        )
    draws = options.get("draws", 20)
    samples = options.get("samples", 4000)
    responses = options.get("responses")
    theta = np.atleast_2d(np.asarray(patterns, dtype=np.float64))
    truth = partition.classify(theta)
    base = simulate(theta) if responses is None else np.asarray(responses, dtype=np.float64)
    given = options.get("records")
    if given is not None:
        given = [np.asarray(r, dtype=np.float64) for r in given]
        shapes = {r.shape[::2] for r in given}
        if (
            len(given) != len(stds)
            or shapes != {(theta.shape[0], base.shape[1])}
            or len({r.shape[1] for r in given}) != 1
        ):
            raise ValueError(
                f"records must be one (N, D, T) array per std, N = {theta.shape[0]} patterns "
                f"and T = {base.shape[1]} samples, the same D for all; received "
                f"{len(given)} arrays of shapes {[list(r.shape) for r in given]}"
            )
        draws = given[0].shape[1]
    jacobian = _jacobian(simulate, partition, theta, base, options.get("step", 1e-3))
    rng = np.random.default_rng(options.get("seed", 0))
    correct = np.zeros((len(stds), theta.shape[0], draws), dtype=bool)
    for s, std in enumerate(stds):
        if std == 0:
            correct[s] = True
            continue
        for n in range(theta.shape[0]):
            precision = jacobian[n].T @ jacobian[n] / std**2
            # The scores J^T (y - x) / std^2 of records y = x + std eps, linearised.
            if given is None:
                scores = rng.standard_normal((draws, base.shape[1])) @ jacobian[n] / std
            else:
                scores = (given[s][n] - base[n]) @ jacobian[n] / std**2
            masses = _truncated_class_masses(partition, theta[n], precision, scores, samples, rng)
            correct[s, n] = masses.argmax(axis=1) == truth[n]
    return correct


def linearized_bayes_accuracy(
    simulate: Simulate,
    partition: Partition | Dichotomy,
    patterns: NDArray[np.float64],
    stds: Sequence[float],
    **options: Unpack[LinearizedOptions],
) -> list[float]:
    r"""Accuracy of the Bayes classifier of the pattern classes, the response linearised.

    For a test pattern :math:`\theta^*` the response is linearised,
    :math:`x(\theta) \approx x(\theta^*) + J (\theta - \theta^*)` (J by one-sided finite
    differences, ``step`` of the space's width), so that under white noise of std
    :math:`\sigma` and the uniform prior the posterior of the knot values given a record
    :math:`y = x(\theta^*) + \sigma \varepsilon` is

    .. math::

        p(\theta \mid y) \propto \exp\left(-\tfrac12 \delta^T \frac{J^T J}{\sigma^2} \delta
        + \delta^T \frac{J^T (y - x(\theta^*))}{\sigma^2}\right)
        \mathbb{1}[\theta \in \Theta], \qquad \delta = \theta - \theta^*,

    a Gaussian truncated to the space (:math:`J^T J` may be singular). The Bayes decision is
    the class of most mass of this truncated posterior (``samples`` importance-weighted draws);
    the accuracy is how often that decision is the pattern's class, over ``draws`` records per
    pattern: the accuracy of the Bayes classifier itself on these patterns, which no classifier
    of the records exceeds on average over the uniform prior, as far as the response is linear
    over the posterior's width (:func:`sampled_bayes_check` checks that). On patterns drawn
    from the uniform prior it is never below chance (the largest class's share of the box).

    Args:
        simulate: responses (n, T) of patterns (n, K).
        partition: the pattern classes.
        patterns: (N, K) test patterns inside the space.
        stds: white-noise standard deviations; 0 gives 1.0 (the response identifies the pattern).
        **options: ``draws`` (noise draws per test pattern, 20), ``samples`` (posterior samples
            per draw, 4000), ``step`` (finite-difference step as a fraction of each knot's
            range, 1e-3), ``seed`` (seed or :class:`numpy.random.SeedSequence` of the draws, 0),
            ``responses`` ((N, T) the patterns' responses if already simulated).

    Returns:
        One accuracy per std.
    """
    correct = linearized_bayes_correct(simulate, partition, patterns, stds, **options)
    return [float(c.mean()) for c in correct]


@dataclass(frozen=True)
class BayesCheck:
    r"""One test pattern's records, decided by the linearised and by the sampled posterior.

    Attributes:
        truth: the pattern's class.
        std: the noise std.
        linearized: (D,) the class of most linearised posterior mass in the space, per record.
        sampled: (D,) the class of most importance-sampled posterior mass, per record.
        linearized_mass: (D, C) the linearised posterior's class masses, truncated to the space.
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
    proposal is an equal mixture of :math:`N(\theta^*, s^2 \Sigma)` over ``scales``,
    restricted to the space, with :math:`\Sigma^{-1} = J^T J / \sigma^2 + \mathrm{diag}(12 /
    w^2)` (the linearised posterior's precision plus that of the box's uniform prior, w the
    box's widths: as wide as the posterior where it lies inside the box, no wider than the box
    where a knot is weakly identified); its ``samples`` draws are simulated once and weighed
    for every record by :math:`\exp(-\lVert y_d - x(\theta_i) \rVert^2 / 2\sigma^2) /
    q(\theta_i)`. The linearised decision on the same record is the class of most mass of the
    linearised posterior truncated to the space, as :func:`linearized_bayes_accuracy` takes it.

    Args:
        simulate: responses (n, T) of patterns (n, K).
        partition: the pattern classes.
        pattern: (K,) the true knot values, inside the space.
        std: the white noise's std (> 0).
        draws: noisy records to draw.
        records: (D, T) the noisy records themselves instead (then ``draws`` is D).
        samples: proposal draws (simulations).
        scales: the proposal's widths in standard deviations of :math:`\Sigma`.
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
    precision = information / std**2
    # The proposal's Gaussian: the linearised posterior about the pattern, the box's uniform prior
    # taken as the Gaussian of its variance, so that it is never much wider than the box.
    covariance = np.linalg.inv(precision + _box_precision(space))
    root = np.linalg.cholesky(covariance)
    widths = np.asarray(scales, dtype=np.float64)

    # A knot of zero width is pinned at its bound; the proposal's density is that of the free
    # knots (the covariance has no coupling to a pinned knot: its Jacobian column is zero).
    free = space.upper > space.lower
    cloud = np.empty((0, space.dim))
    while cloud.shape[0] < samples:  # the mixture restricted to the space, by rejection
        pick = widths[rng.integers(len(widths), size=samples)]
        more = theta + pick[:, None] * (rng.standard_normal((samples, space.dim)) @ root.T)
        more[:, ~free] = space.lower[~free]
        cloud = np.concatenate([cloud, more[space.contains(more)]])
    cloud = cloud[:samples]
    responses = simulate(cloud)  # (S, T)
    log_q = _log_proposal(cloud[:, free], theta[0, free], covariance[free][:, free], widths)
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
    effective = np.zeros(draws)
    squares = np.einsum("st,st->s", responses, responses)
    for d, record in enumerate(records):
        log_w = -(squares - 2.0 * responses @ record) / (2.0 * std**2) - log_q
        w = np.exp(log_w - log_w.max())
        w /= w.sum()
        effective[d] = 1.0 / np.sum(w**2)
        sampled_mass[d] = np.bincount(classes, weights=w, minlength=num_classes)
    scores = (records - base) @ jacobian / std**2
    linearized_mass = _truncated_class_masses(
        partition, theta[0], precision, scores, linearized_samples, rng
    )
    return BayesCheck(
        truth=truth,
        std=float(std),
        linearized=linearized_mass.argmax(axis=1).astype(np.int64),
        sampled=sampled_mass.argmax(axis=1).astype(np.int64),
        linearized_mass=linearized_mass,
        sampled_mass=sampled_mass,
        effective_samples=effective,
        nonlinearity=nonlinearity,
        simulations=int(1 + space.dim + samples),
    )
