"""Time per segment of the unknown's abscissa, and knots at its quantiles, against exact answers."""

import numpy as np
import pytest

from torchreal.sim import quantile_knots, segment_times


def test_an_exponential_decay_spends_log_ratios_of_time_in_each_segment():
    """w(t) = e^{-t} on [0, 10): the time with w in [a, b) is ln(b / a)."""
    t = np.linspace(0.0, 10.0, 1_000_000, endpoint=False)
    rates = np.exp(-t) * np.where(np.arange(t.size) % 2, 1.0, -1.0)  # the sign does not matter
    knots = np.array([1e-3, 1e-2, 1e-1, 0.5])
    shares = segment_times(rates, knots)
    exact = np.array([10 - np.log(1e3), np.log(10), np.log(10), np.log(5), np.log(2)]) / 10
    assert shares.sum() == pytest.approx(1.0)
    assert shares == pytest.approx(exact, abs=1e-5)


def test_quantile_knots_give_every_segment_its_share():
    t = np.linspace(0.0, 10.0, 200_001)
    rates = np.stack([np.exp(-t), 2 * np.exp(-t)])
    knots = quantile_knots(rates, 4)
    assert knots[-1] == pytest.approx(2.0)
    assert segment_times(rates.ravel(), knots)[:4] == pytest.approx(np.full(4, 0.25), abs=1e-4)
    lower = quantile_knots(rates, 4, top=0.8)
    assert segment_times(rates.ravel(), lower)[:4] == pytest.approx(np.full(4, 0.2), abs=1e-4)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="knots must be increasing"):
        segment_times(np.ones(5), [2.0, 1.0])
    with pytest.raises(ValueError, match="rates must be a non-empty array of finite values"):
        segment_times([np.nan, 1.0], [1.0])
    with pytest.raises(ValueError, match="num_knots must be a positive integer"):
        quantile_knots(np.ones(5), 0)
    with pytest.raises(ValueError, match="top must lie in"):
        quantile_knots(np.ones(5), 2, top=1.5)
    with pytest.raises(ValueError, match="no 2 distinct positive knots"):
        quantile_knots(np.zeros(5), 2)
