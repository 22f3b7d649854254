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


def _quarters():
    """The unit square cut at 0.5 on the first knot, each half at 0.5 on the second: 4 classes."""
    space = PiecewiseLinearSpace([1, 2], [0.0, 0.0], [1.0, 1.0])
    tree = SplitTree()
    tree.split(0, 0, 0.5)
    tree.split(0, 1, 0.5)
    tree.split(1, 1, 0.5)
    return Partition(space, tree, np.zeros(4), 1.0)


TIME = np.linspace(0.0, 4.0, 160)


def _weak_decay(theta):
    """A 1 Hz oscillation decaying at 0.5 + theta_0 + 1e-5 theta_1 1/s: the second knot is one the
    decay barely reaches, its posterior some 10^4 times wider than the box."""
    theta = np.atleast_2d(theta)
    rate = 0.5 + theta[:, :1] + 1e-5 * theta[:, 1:2]
    return np.exp(-rate * TIME) * np.sin(2 * np.pi * TIME)


def _weak_std(posterior_std=0.1):
    """The noise std that gives the first knot a posterior std ``posterior_std`` near (0.5, 0.5)."""
    centre = np.array([[0.5, 0.5]])
    slope = (_weak_decay(centre + [[1e-6, 0.0]]) - _weak_decay(centre)) / 1e-6
    return posterior_std * float(np.linalg.norm(slope))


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


def test_the_records_another_method_saw_are_decided_as_the_exact_posterior_decides():
    """Given the noisy records themselves (records=), each is decided by its own posterior:
    on x = a theta with one cut at 0.5, the side of the cut its least-squares estimate falls
    on, record by record, not merely at the same rate (where it falls 0.02 or more from the
    cut; nearer, the two sides' masses are within the importance sampling's error)."""
    partition = _halves()
    simulate = lambda theta: np.atleast_2d(theta)[:, :1] * A  # noqa: E731
    patterns = np.array([[0.45], [0.52], [0.8]])
    std = 0.1 * float(np.linalg.norm(A))
    rng = np.random.default_rng(12)
    records = simulate(patterns)[:, None, :] + std * rng.standard_normal((3, 40, A.size))
    correct = linearized_bayes_correct(
        simulate, partition, patterns, [std, 0.0], records=[records, records], samples=2000
    )
    estimate = records @ A / (A @ A)  # (3, 40) least squares
    expected = (estimate > 0.5) == (patterns[:, :1] > 0.5)
    assert correct.shape == (2, 3, 40) and correct[1].all()
    clear = np.abs(estimate - 0.5) >= 0.02
    assert clear.mean() > 0.8
    assert np.array_equal(correct[0][clear], expected[clear])
    assert 0 < expected.mean() < 1  # some records fall on the wrong side
    with pytest.raises(ValueError, match=r"one \(N, D, T\) array per std"):
        linearized_bayes_correct(simulate, partition, patterns, [std], records=[records[:2]])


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
    with pytest.raises(TypeError, match=r"unexpected keyword arguments \['sample'\]"):
        linearized_bayes_accuracy(simulate, partition, np.array([[0.4]]), [0.1], sample=10)


def test_linearized_masses_are_the_posterior_truncated_to_the_box():
    """x = a theta, one cut at 0.5: the linearised class masses are those of the Gaussian
    N(theta_hat, s^2) truncated to [0, 1] and renormalised, by the normal CDF: near the edge,
    where a third of the posterior lies outside, and well inside, where truncation is nothing."""
    partition = _halves()
    simulate = lambda theta: np.atleast_2d(theta)[:, :1] * A  # noqa: E731
    rng = np.random.default_rng(5)
    for pattern, posterior_std in ((0.95, 0.25), (0.3, 0.03)):
        std = posterior_std * np.linalg.norm(A)
        base = simulate(np.array([[pattern]]))[0]
        records = base + std * rng.standard_normal((6, base.shape[0]))
        check = sampled_bayes_check(
            simulate,
            partition,
            np.array([pattern]),
            std,
            records=records,
            samples=256,
            linearized_samples=20_000,
            rng=rng,
        )
        centre = records @ A / (A @ A)  # the least-squares estimate of each record
        cdf = stats.norm.cdf((np.array([[0.0, 0.5, 1.0]]) - centre[:, None]) / posterior_std)
        above = (cdf[:, 2] - cdf[:, 1]) / (cdf[:, 2] - cdf[:, 0])
        assert np.allclose(check.linearized_mass[:, 1], above, atol=0.01), (
            check.linearized_mass[:, 1],
            above,
        )
    untruncated = 1.0 - stats.norm.cdf((0.5 - centre) / posterior_std)
    assert np.allclose(above, untruncated, atol=1e-6)  # well inside: the box changes nothing


def test_linearized_estimate_of_a_weak_knot_is_its_exact_value_not_below_chance():
    """The second knot barely moves the response: its posterior is flat over the box, so the
    Bayes decision is right on the first knot with Phi(d / s) and on the second by the halves'
    equal mass, a coin: the accuracy is 0.5 Phi(d / s), never below chance (1/4). Counting
    clouds that leave the box as wrong gave 0."""
    partition = _quarters()
    std = _weak_std(0.1)
    patterns = np.array([[0.05, 0.2], [0.35, 0.9], [0.5 + 1e-3, 0.6], [0.8, 0.3]])
    draws = 400
    correct = linearized_bayes_correct(
        _weak_decay, partition, patterns, [std], draws=draws, samples=2000, seed=7
    )
    rate = correct[0].mean(axis=1)
    exact = 0.5 * stats.norm.cdf(np.abs(patterns[:, 0] - 0.5) / 0.1)
    binomial = np.sqrt(exact * (1 - exact) / draws)
    assert np.all(np.abs(rate - exact) <= 4 * binomial + 0.02), (rate, exact)
    uniform = np.random.default_rng(8).uniform(0.0, 1.0, (16, 2))
    accuracy = linearized_bayes_accuracy(
        _weak_decay, partition, uniform, [std], draws=25, samples=2000, seed=9
    )
    expected = float(np.mean(0.5 * stats.norm.cdf(np.abs(uniform[:, 0] - 0.5) / 0.1)))
    assert accuracy[0] > 0.25 + 0.1, accuracy  # chance is 1/4
    assert accuracy[0] == pytest.approx(expected, abs=0.07)


def test_linearized_masses_of_a_weak_knot_agree_with_the_sampled_reference():
    """On the weakly identified decay, the same records decided by the truncated linearised
    posterior and by importance sampling with the response itself (a posterior narrow enough on
    the first knot for the linearisation to hold, near the cut and at the box's corner): per
    record the class masses differ by less than 0.08 in total variation, 0.04 on average, what
    the two samples' errors allow (a reference of at least 300 effective samples: 0.03 per
    class; 4000 linearised draws). The second knot's halves hold equal mass under both."""
    partition = _quarters()
    std = _weak_std(0.03)
    rng = np.random.default_rng(10)
    for pattern in ([0.48, 0.1], [0.53, 0.55], [0.97, 0.9]):
        check = sampled_bayes_check(
            _weak_decay, partition, np.array(pattern), std, draws=12, samples=4000, rng=rng
        )
        assert check.nonlinearity < 0.01 and np.all(check.effective_samples > 300)
        variation = 0.5 * np.abs(check.linearized_mass - check.sampled_mass).sum(axis=1)
        assert variation.max() < 0.08 and variation.mean() < 0.04, (pattern, variation)
        for mass in (check.sampled_mass, check.linearized_mass):
            lower_half = mass[:, [0, 1]].sum(axis=1)  # classes 0 and 1: theta_1 < 0.5
            assert np.allclose(lower_half, 0.5, atol=0.06), (pattern, lower_half)


def test_a_knot_of_zero_width_is_held_at_its_bound():
    """x = a theta_0 + b theta_1 with theta_1 fixed (lower = upper = 0.25): both estimates are
    those of the free knot alone, the truncated Gaussian's masses by the normal CDF; the
    linearised accuracy is a number, not NaN."""
    space = PiecewiseLinearSpace([1, 2], [0.0, 0.25], [1.0, 0.25])
    tree = SplitTree()
    tree.split(0, 0, 0.5)
    partition = Partition(space, tree, np.zeros(2), 1.0)
    b = np.cos(A)
    simulate = lambda theta: np.atleast_2d(theta)[:, :1] * A + np.atleast_2d(theta)[:, 1:] * b  # noqa: E731
    rng = np.random.default_rng(9)
    pattern, posterior_std = np.array([0.9, 0.25]), 0.2
    std = posterior_std * np.linalg.norm(A)
    base = simulate(pattern[None])[0]
    records = base + std * rng.standard_normal((6, base.shape[0]))
    check = sampled_bayes_check(
        simulate,
        partition,
        pattern,
        std,
        records=records,
        samples=4096,
        linearized_samples=20_000,
        rng=rng,
    )
    centre = (records - 0.25 * b) @ A / (A @ A)
    cdf = stats.norm.cdf((np.array([[0.0, 0.5, 1.0]]) - centre[:, None]) / posterior_std)
    above = (cdf[:, 2] - cdf[:, 1]) / (cdf[:, 2] - cdf[:, 0])
    assert np.allclose(check.linearized_mass[:, 1], above, atol=0.01)
    assert np.allclose(check.sampled_mass[:, 1], above, atol=0.05)
    accuracy = linearized_bayes_accuracy(simulate, partition, pattern[None], [std], draws=4)
    assert np.isfinite(accuracy).all() and 0.5 <= accuracy[0] <= 1.0


@pytest.mark.slow
def test_the_linearised_decision_agrees_with_the_sampled_one_on_the_appendages_weak_knot():
    """A structure of the suite, the appendage, whose last knot (0.44 rad/s, where the decay
    barely reaches) is weakly identified at SNR 7.5: cut in half on it (and on the first knot),
    a pattern at 0.49 and one at 0.51 of its range read each half's mass anywhere from 0.44 to
    0.93 record by record. The truncated linearised posterior decides as the sampled one does on
    14 of the 16 records (measured; 12 asserted), and their class masses differ by 0.04 in
    total variation on average (0.1 asserted; 512 proposal draws, an effective 50: the sampled
    masses are good to about 0.07)."""
    from torchreal.sim import StructureDescription

    structure = StructureDescription.from_config({"appendage": {"duration": 12.0}}).build(nthread=1)
    space = structure.parameter_space
    tree = SplitTree()
    tree.split(0, 3, float(space.lower[3] + 0.5 * (space.upper[3] - space.lower[3])))
    tree.split(1, 0, float(space.lower[0] + 0.5 * (space.upper[0] - space.lower[0])))
    partition = Partition(space, tree, np.zeros(3), 0.0)
    middle = structure.simulate(space.lower + 0.5 * (space.upper - space.lower))
    std = float(np.sqrt((middle**2).mean())) / 7.5
    rng = np.random.default_rng(3)
    agree, variation, weak = 0, [], []
    for unit in ([0.2, 0.5, 0.5, 0.49], [0.7, 0.4, 0.6, 0.51]):
        pattern = space.lower + np.array(unit) * (space.upper - space.lower)
        check = sampled_bayes_check(
            structure.simulate, partition, pattern, std, draws=8, samples=512, rng=rng
        )
        agree += int((check.linearized == check.sampled).sum())
        variation.append(0.5 * np.abs(check.linearized_mass - check.sampled_mass).sum(axis=1))
        weak.append(check.sampled_mass.max(axis=1))
    assert agree >= 12, agree
    assert float(np.concatenate(variation).mean()) < 0.1
    assert float(np.concatenate(weak).min()) < 0.8  # the weak knot leaves records undecided
