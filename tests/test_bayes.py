"""The Bayes decision: the linearised estimate and the sampled reference, against exact ones."""

import numpy as np
import pytest
from scipy import stats

from torchreal.evaluation.bayes import (
    linearized_bayes_accuracy,
    linearized_bayes_correct,
    sampled_bayes_check,
)
from torchreal.patterns import Partition, PiecewiseLinearSpace, SplitTree


def _halves(dim=1):
    """The unit box, one cut at 0.5 on the first knot: two classes."""
    space = PiecewiseLinearSpace(list(range(1, dim + 1)), [0.0] * dim, [1.0] * dim)
    tree = SplitTree()
    tree.split(0, 0, 0.5)
    return Partition(space, tree, np.zeros(2), 1.0)


A = np.linspace(1.0, 2.0, 8)


def _grid_mass_above_cut(record, response, std, cut=0.5):
    """Exact posterior mass of theta > cut by quadrature on a dense grid (uniform prior)."""
    grid = np.linspace(0.0, 1.0, 200_001)
    residual = record[None, :] - response(grid[:, None])
    log_like = -np.sum(residual**2, axis=1) / (2 * std**2)
    weight = np.exp(log_like - log_like.max())
    return weight[grid > cut].sum() / weight.sum()


def test_linearized_correct_matches_the_exact_accuracy_of_a_linear_response():
    """x = a theta, one cut at 0.5 in the unit box: the Bayes decision is the side of the cut
    the least-squares estimate falls on (the box is symmetric about the cut), so a pattern at
    distance d from the cut is decided right with probability Phi(d / s), s the posterior std."""
    partition = _halves()
    simulate = lambda theta: np.atleast_2d(theta)[:, :1] * A  # noqa: E731
    patterns = np.array([[0.4], [0.7], [0.95]])
    posterior_stds = np.array([0.1, 0.25])  # of theta: the noise std over |a|
    stds = [0.0, *(posterior_stds * np.linalg.norm(A))]
    draws = 1000
    correct = linearized_bayes_correct(
        simulate, partition, patterns, stds, draws=draws, samples=1000, seed=3
    )
    assert correct.shape == (3, 3, draws) and correct[0].all()  # no noise: always right
    distance = np.abs(patterns[:, 0] - 0.5)
    for s, posterior_std in enumerate(posterior_stds, start=1):
        exact = stats.norm.cdf(distance / posterior_std)
        binomial = np.sqrt(exact * (1 - exact) / draws)
        rate = correct[s].mean(axis=1)
        assert np.all(np.abs(rate - exact) <= 4 * binomial + 1e-3), (posterior_std, rate, exact)
    # The accuracy is the mean of these draws, the same draws for the same seed.
    few = linearized_bayes_correct(simulate, partition, patterns, stds, draws=5, seed=4)
    accuracy = linearized_bayes_accuracy(simulate, partition, patterns, stds, draws=5, seed=4)
    assert accuracy == [float(c.mean()) for c in few]


def test_sampled_check_equals_the_exact_posterior_of_a_linear_response():
    """Linear response: both posteriors are the exact one; their class masses agree with a grid."""
    partition = _halves()
    simulate = lambda theta: np.atleast_2d(theta)[:, :1] * A  # noqa: E731
    std = 0.1 * np.linalg.norm(A)  # posterior std of theta: 0.1
    check = sampled_bayes_check(
        simulate,
        partition,
        np.array([0.45]),
        std,
        draws=30,
        samples=4000,
        rng=np.random.default_rng(0),
    )
    assert check.truth == 0 and check.nonlinearity < 1e-12
    assert check.simulations == 1 + 1 + 4000
    assert np.all(check.effective_samples > 500)
    assert np.allclose(check.sampled_mass.sum(axis=1), 1.0)
    assert np.max(np.abs(check.sampled_mass - check.linearized_mass)) < 0.05
    assert np.mean(check.sampled == check.linearized) >= 0.9


def test_sampled_check_follows_a_nonlinear_posterior_the_linearisation_misses():
    """x = a theta^3 near 0.45: the sampled masses match quadrature, the linearised ones do not."""
    partition = _halves()
    cube = lambda theta: np.atleast_2d(theta)[:, :1] ** 3 * A  # noqa: E731
    std = 0.05 * np.linalg.norm(A)
    base = cube(np.array([[0.45]]))[0]
    rng = np.random.default_rng(1)
    records = base + std * rng.standard_normal((8, base.shape[0]))
    check = sampled_bayes_check(
        cube,
        partition,
        np.array([0.45]),
        std,
        records=records,
        samples=4000,
        scales=(2.0, 4.0),
        rng=rng,
    )
    exact = np.array([_grid_mass_above_cut(r, lambda t: t**3 * A, std) for r in records])
    assert check.nonlinearity > 0.1
    sampled_error = np.abs(check.sampled_mass[:, 1] - exact)
    linear_error = np.abs(check.linearized_mass[:, 1] - exact)
    assert sampled_error.max() < 0.03, sampled_error
    assert linear_error.mean() > 2 * sampled_error.mean(), (linear_error, sampled_error)


def test_sampled_check_refuses_bad_arguments():
    partition = _halves()
    simulate = lambda theta: np.atleast_2d(theta)[:, :1] * A  # noqa: E731
    with pytest.raises(ValueError, match="std must be positive"):
        sampled_bayes_check(simulate, partition, np.array([0.4]), 0.0)
    with pytest.raises(ValueError, match="inside the space"):
        sampled_bayes_check(simulate, partition, np.array([1.5]), 0.1)
    with pytest.raises(ValueError, match=r"records must be \(D, 8\)"):
        sampled_bayes_check(simulate, partition, np.array([0.4]), 0.1, records=np.zeros((2, 7)))
