"""Noise models: their statistics (KS tests), the SNR reached, the envelope and its floor."""

import numpy as np
import pytest
import torch
from scipy import stats

from torchreal.data import ComposeNoise, GaussianNoise, ProportionalNoise, snr
from torchreal.data.noise import local_rms

T = 0.01 * torch.arange(5000, dtype=torch.float64)
SIGNAL = 0.005 * torch.exp(-0.06 * T) * torch.sin(2 * torch.pi * 1.47 * T)


def test_fixed_std_noise_is_gaussian_with_that_std():
    g = torch.Generator().manual_seed(0)
    noise = GaussianNoise(std=1e-4)(SIGNAL, g) - SIGNAL
    assert stats.kstest((noise / 1e-4).numpy(), "norm").pvalue > 0.01
    assert noise.std().item() == pytest.approx(1e-4, rel=0.05)


@pytest.mark.parametrize("target", [30.0, 15.0, 10.0, 7.5])
def test_snr_noise_reaches_the_snr(target):
    g = torch.Generator().manual_seed(1)
    batch = SIGNAL.expand(64, -1)
    noisy = GaussianNoise(snr=target)(batch, g)
    reached = snr(batch, noisy)
    assert reached.mean().item() == pytest.approx(target, rel=0.01)
    std = SIGNAL.pow(2).mean().sqrt() / target
    assert stats.kstest(((noisy - batch) / std).flatten().numpy(), "norm").pvalue > 0.01


def test_proportional_noise_follows_the_envelope_down_to_the_floor():
    g = torch.Generator().manual_seed(2)
    transform = ProportionalNoise(level=0.2, floor=1e-4)
    noise = transform(SIGNAL, g) - SIGNAL
    std = transform.std(SIGNAL)
    assert stats.kstest((noise / std).numpy(), "norm").pvalue > 0.01
    assert std.min().item() == pytest.approx(1e-4)
    envelope = local_rms(SIGNAL, 136)
    early = envelope > 1e-3
    np.testing.assert_allclose(std[early].numpy(), 0.2 * envelope[early].numpy())
    assert (std[-500:] == 1e-4).all()  # the decayed tail sits at the floor


def test_local_rms_of_a_sinusoid():
    rms = local_rms(torch.sin(2 * torch.pi * 1.47 * T), 136)
    assert rms[200:-200].numpy() == pytest.approx(np.full(4600, 0.5**0.5), abs=0.02)


def test_seeded_and_composable():
    a = GaussianNoise(std=1e-4)(SIGNAL, torch.Generator().manual_seed(5))
    b = GaussianNoise(std=1e-4)(SIGNAL, torch.Generator().manual_seed(5))
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    both = ComposeNoise(GaussianNoise(std=1e-4), GaussianNoise(std=1e-4))
    extra = both(SIGNAL, torch.Generator().manual_seed(6)) - SIGNAL
    assert extra.std().item() == pytest.approx(2**0.5 * 1e-4, rel=0.05)


def test_bad_noise_arguments():
    with pytest.raises(ValueError, match="exactly one of std and snr"):
        GaussianNoise()
    with pytest.raises(ValueError, match="snr must be positive"):
        GaussianNoise(snr=0)
    with pytest.raises(ValueError, match="non-negative"):
        ProportionalNoise(level=-1, floor=0)
    with pytest.raises(TypeError, match="floating-point"):
        GaussianNoise(std=1.0)(torch.zeros(3, dtype=torch.int64))
