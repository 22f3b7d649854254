"""The misfit test: the spectral noise level, the statistic, the calibrated threshold."""

import math

import numpy as np
import pytest
from scipy import stats

from torchreal.evaluation import (
    misfit_ratio,
    misfit_threshold,
    noise_weights,
    spectral_noise_std,
)
from torchreal.model import Calibration
from torchreal.sim import StructureDescription, default_window


@pytest.fixture(scope="module", params=["station", "appendage"])
def clean(request):
    """(12, T) clean responses of a built-in structure and its proportional window, samples."""
    options = {"duration": 8.0} if request.param == "station" else {"duration": 10.0}
    structure = StructureDescription.from_config({request.param: options}).build(nthread=1)
    patterns = structure.parameter_space.sample(12, np.random.default_rng(4))
    window = max(1, round(default_window(structure) / structure.dt))
    return np.atleast_2d(structure.simulate(patterns)), window


def _decay(samples_per_period: float, size: int = 4000) -> np.ndarray:
    t = np.arange(size)
    return np.exp(-t / 3000) * np.sin(2 * np.pi * t / samples_per_period)


@pytest.mark.parametrize("snr", [100.0, 30.0, 7.5])
def test_the_noise_level_is_read_from_the_spectrum_of_either_structure(clean, snr):
    responses, _ = clean
    rng = np.random.default_rng(int(snr))
    estimates = []
    for response in responses:
        std = response.std() / snr
        record = response + std * rng.standard_normal(response.size)
        estimates.append(spectral_noise_std(record, response) / std)
    # Each estimate holds some 100 Welch bins' median: a few per cent.
    assert np.median(estimates) == pytest.approx(1.0, abs=0.03)
    assert max(abs(e - 1) for e in estimates) < 0.12


def test_a_mode_sampled_at_few_samples_a_period_does_not_read_as_noise():
    """The estimate second differences gave: the signal's own curvature at 20 samples a period."""
    signal = _decay(20.0)
    std = 1e-3
    record = signal + std * np.random.default_rng(0).standard_normal(signal.size)
    assert spectral_noise_std(record, signal) == pytest.approx(std, rel=0.08)
    second = record[2:] - 2 * record[1:-1] + record[:-2]
    curvature = np.median(np.abs(second)) / 0.6745 / math.sqrt(6.0)
    assert curvature > 15 * std  # what the old estimate read: the mode, not the noise
    # Another structure's mode in the record, absent from the fit, moves the median little.
    other = 0.5 * _decay(7.3)
    assert spectral_noise_std(record + other, signal) == pytest.approx(std, rel=0.15)
    # Without noise no bin is quiet: the quarter the fit explains least stand in, and the
    # estimate errs high (the signal's own power there), never low; a record of zeros has none.
    assert spectral_noise_std(signal, signal) > 0.0
    assert spectral_noise_std(np.zeros(4000), np.zeros(4000)) == 0.0


def test_the_ratio_is_one_for_noise_and_large_for_another_structure():
    rng = np.random.default_rng(1)
    signal = _decay(40.0)
    noise = 1e-2 * rng.standard_normal(signal.size)
    ratio = misfit_ratio(-noise, signal + noise, num_parameters=0)
    assert ratio == pytest.approx(1.0, abs=0.06)
    wrong = 0.2 * _decay(37.0)  # a mode 8 % off, left in the residual
    assert misfit_ratio(-noise - wrong, signal + noise + wrong, num_parameters=0) > 5
    # The fit's resolution is the floor of a record without noise.
    jacobian = np.ones((signal.size, 2))
    assert misfit_ratio(np.zeros_like(signal), signal, num_parameters=2) == 0.0
    # A record of zeros shows no noise: a residual is then infinitely many noise levels, and
    # the fit's resolution is its floor.
    zeros = np.zeros_like(signal)
    assert math.isinf(misfit_ratio(np.full_like(signal, 1e-3), zeros, num_parameters=2))
    floor = misfit_ratio(
        np.full_like(signal, 1e-3), zeros, num_parameters=2, jacobian=jacobian, tolerance=1e-3
    )
    # rms 1e-3 x sqrt(T / (T - 2)) over tol |J|_F / sqrt(T) = 1e-3 sqrt(2).
    assert floor == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    with pytest.raises(ValueError, match=r"\(T,\) of one length, received \(4000,\) and \(3,\)"):
        spectral_noise_std(signal, signal[:3])
    with pytest.raises(ValueError, match="30 samples is too short"):
        spectral_noise_std(signal[:30], signal[:30])


def test_the_threshold_holds_its_false_alarm_rate_on_fresh_noise(clean):
    responses, window = clean
    threshold = misfit_threshold(responses, window_samples=window, false_alarm=0.1, seed=0)
    assert 1.0 < threshold < 1.2
    # Fresh draws (another seed) at the same SNRs, both noise models: 10 % above it.
    rng = np.random.default_rng(99)
    above, total = 0, 0
    for response in responses:
        envelope = noise_weights(response, "proportional", window) ** -1
        for snr in (100.0, 30.0, 15.0, 7.5):
            for noise, std in (("white", response.std() / snr), ("proportional", envelope / snr)):
                record = response + std * rng.standard_normal(response.size)
                weights = noise_weights(record, noise, window)
                ratio = misfit_ratio(
                    (response - record) * weights, record * weights, num_parameters=0
                )
                above += ratio > threshold
                total += 1
    low, high = stats.binom.interval(0.999, total, 0.1)
    assert low <= above <= high
    assert misfit_threshold(responses, window_samples=window) > threshold  # 1 %: higher
    with pytest.raises(ValueError, match=r"false_alarm must lie in \(0, 1\), received 1.5"):
        misfit_threshold(responses, window_samples=window, false_alarm=1.5)
    with pytest.raises(ValueError, match="at least one response that moves"):
        misfit_threshold(np.zeros((2, 800)), window_samples=window)


def test_the_calibration_records_the_threshold_and_refuses_a_bad_one():
    fields = {"dt": 0.01, "num_samples": 800, "reject_distance": 1.0, "num_classes": 4}
    calibration = Calibration(**fields, misfit_threshold=1.05, misfit_false_alarm=0.01)
    assert Calibration.from_dict(calibration.to_dict()) == calibration
    old = Calibration.from_dict(fields)  # a directory written before the test: none recorded
    assert old.misfit_threshold is None and old.to_dict()["misfit_threshold"] is None
    with pytest.raises(ValueError, match="field misfit_threshold must be positive"):
        Calibration.from_dict(fields | {"misfit_threshold": 0.0, "misfit_false_alarm": 0.01})
    with pytest.raises(ValueError, match="misfit_false_alarm is out of range"):
        Calibration.from_dict(fields | {"misfit_threshold": 1.1})
