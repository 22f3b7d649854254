"""Noise models: their statistics (KS tests), the SNR reached, the envelope and its floor, the
exact CPU draws the committed results depend on, and the same draws on any device."""

import hashlib

import numpy as np
import pytest
import torch
from scipy import stats

from torchreal.data import ComposeNoise, GaussianNoise, ProportionalNoise, RandomNoise, snr
from torchreal.data.noise import local_rms

T = 0.01 * torch.arange(5000, dtype=torch.float64)
SIGNAL = 0.005 * torch.exp(-0.06 * T) * torch.sin(2 * torch.pi * 1.47 * T)
W = round(2 / 1.47 / 0.01)  # the window: two periods of the signal's 1.47 Hz, in samples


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
    transform = ProportionalNoise(level=0.2, floor=1e-4, window_samples=W)
    noise = transform(SIGNAL, g) - SIGNAL
    std = transform.std(SIGNAL)
    assert stats.kstest((noise / std).numpy(), "norm").pvalue > 0.01
    assert std.min().item() == pytest.approx(1e-4)
    envelope = local_rms(SIGNAL, W)
    early = envelope > 1e-3
    np.testing.assert_allclose(std[early].numpy(), 0.2 * envelope[early].numpy())
    assert (std[-500:] == 1e-4).all()  # the decayed tail sits at the floor


def test_local_rms_of_a_sinusoid():
    rms = local_rms(torch.sin(2 * torch.pi * 1.47 * T), W)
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
        ProportionalNoise(level=-1, floor=0, window_samples=W)
    with pytest.raises(TypeError, match="floating-point"):
        GaussianNoise(std=1.0)(torch.zeros(3, dtype=torch.int64))


def test_the_window_is_the_callers_and_0_2_s_keyword_still_sets_it():
    with pytest.warns(DeprecationWarning, match="without window_samples.*default_window"):
        assert ProportionalNoise(0.1, 1e-4).window_samples == 136  # 0.2's, the station's
    with pytest.raises(ValueError, match="window_samples must be an integer, received nan"):
        ProportionalNoise(0.1, 1e-4, float("nan"))
    with pytest.warns(DeprecationWarning), pytest.raises(TypeError, match="window_samples alone"):
        ProportionalNoise(0.1, 1e-4, 40, window=50)
    with pytest.raises(ValueError, match="window_samples must be at least 1, received 0"):
        ProportionalNoise(0.1, 1e-4, 0)
    with pytest.raises(ValueError, match="window_samples must be an integer, received 2.5"):
        ProportionalNoise(0.1, 1e-4, 2.5)
    assert ProportionalNoise(0.1, 1e-4, 305).window_samples == 305  # the appendage's 3.05 s
    with pytest.warns(DeprecationWarning, match="spelled window_samples"):
        assert ProportionalNoise(0.1, 1e-4, window=50).window_samples == 50
    with pytest.warns(DeprecationWarning, match="spelled window_samples"):
        assert ProportionalNoise(0.1, 1e-4, window_samples=50, window=50).window_samples == 50
    short, long = ProportionalNoise(0.1, 0.0, 10), ProportionalNoise(0.1, 0.0, 400)
    assert not torch.allclose(short.std(SIGNAL), long.std(SIGNAL))  # the window matters


# A (12, 600) batch of decaying sinusoids of different amplitudes, small enough to hash quickly.
_T = 0.01 * torch.arange(600, dtype=torch.float64)
_BATCH = (0.005 * torch.exp(-0.06 * _T) * torch.sin(2 * torch.pi * 1.47 * _T)) * torch.linspace(
    0.5, 2.0, 12, dtype=torch.float64
)[:, None]


def _cases():
    mixture = RandomNoise(
        GaussianNoise(std=0.0),
        GaussianNoise(snr=10.0),
        ProportionalNoise(0.2, floor=5e-5, window_samples=W),
    )
    both = ComposeNoise(
        GaussianNoise(std=1e-4), ProportionalNoise(0.05, floor=5e-5, window_samples=W)
    )
    return {
        "gaussian_std_f64": (GaussianNoise(std=1e-4), _BATCH, 11),
        "gaussian_snr_f32": (GaussianNoise(snr=15.0), _BATCH.float(), 12),
        "proportional_f64": (ProportionalNoise(0.1, floor=1e-4, window_samples=W), _BATCH, 13),
        "random_f32": (mixture, _BATCH.float().reshape(3, 4, -1), 14),
        "compose_f64": (both, _BATCH, 15),
        "gaussian_small_f32": (GaussianNoise(std=1e-3), _BATCH.float()[:3, :5], 16),
    }


# SHA-256 of the output bytes, computed with the noise code of commit 49ccfc8 (before the draws
# moved to the generator's device): the committed results/*.json depend on these exact draws.
CPU_DIGESTS_AT_49CCFC8 = {
    "gaussian_std_f64": "13294879af8274ade0ff43bc292e834df6575dd069e891a3e8ae7c085406f422",
    "gaussian_snr_f32": "ac434b3ae8995dd76cabd90adc5878a09c329972f568697d5e405f0c89720c2b",
    "proportional_f64": "32ac82425a22a1f8bd3d68888cadcc590c25be222b615b2e6be532780f375be0",
    "random_f32": "cb646033d9d0bf6659ee792267479b8842708cd6e30c702daf5efd96db506d79",
    "compose_f64": "7a96ef4509f862c1e4a6c13ff4f3d656b6a63215aa60df2ec08ce37f5deacafc",
    "gaussian_small_f32": "d6c10c594088f12b67956cbaed893f6a72c60de64fb7c55b3335aafab6325d7c",
}


@pytest.mark.parametrize("name", sorted(CPU_DIGESTS_AT_49CCFC8))
def test_cpu_draws_are_unchanged(name):
    noise, x, seed = _cases()[name]
    out = noise(x, torch.Generator().manual_seed(seed))
    assert out.dtype == x.dtype and out.shape == x.shape
    assert hashlib.sha256(out.numpy().tobytes()).hexdigest() == CPU_DIGESTS_AT_49CCFC8[name]


def test_cpu_draw_is_one_standard_normal_draw_per_value():
    # Reference: the signal plus its standard deviation times randn from the same stream.
    x = _BATCH.float()
    noise = ProportionalNoise(0.1, floor=1e-4, window_samples=W)
    draw = torch.randn(x.shape, generator=torch.Generator().manual_seed(3), dtype=x.dtype)
    expected = x + noise.std(x) * draw
    torch.testing.assert_close(noise(x, torch.Generator().manual_seed(3)), expected, rtol=0, atol=0)


@pytest.mark.parametrize("name", sorted(CPU_DIGESTS_AT_49CCFC8))
def test_a_cpu_generator_draws_for_responses_on_another_device(name):
    # The meta device holds no values, so what can be checked is where the draws were made:
    # the CPU generator advances exactly as it does for the same responses on the CPU, and the
    # output stays on the responses' device with their dtype and shape.
    noise, x, seed = _cases()[name]
    on_meta, on_cpu = torch.Generator().manual_seed(seed), torch.Generator().manual_seed(seed)
    out = noise(x.to("meta"), on_meta)
    noise(x, on_cpu)
    assert out.device.type == "meta"
    assert out.dtype == x.dtype and out.shape == x.shape
    assert torch.equal(on_meta.get_state(), on_cpu.get_state())
    assert not torch.equal(on_meta.get_state(), torch.Generator().manual_seed(seed).get_state())


@pytest.mark.cuda
@pytest.mark.parametrize("name", sorted(CPU_DIGESTS_AT_49CCFC8))
def test_the_same_generator_gives_the_same_noise_on_cuda(name):
    if not torch.cuda.is_available():
        pytest.skip("needs a CUDA device")
    noise, x, seed = _cases()[name]
    expected = noise(x, torch.Generator().manual_seed(seed))
    out = noise(x.cuda(), torch.Generator().manual_seed(seed))
    assert out.device.type == "cuda" and out.dtype == x.dtype
    torch.testing.assert_close(out.cpu(), expected, rtol=1e-6, atol=1e-12)
    # A CUDA generator draws on the GPU whatever the responses' device.
    on_gpu = noise(x.cuda(), torch.Generator("cuda").manual_seed(seed))
    on_host = noise(x, torch.Generator("cuda").manual_seed(seed))
    assert on_host.device.type == "cpu" and on_host.dtype == x.dtype
    torch.testing.assert_close(on_host, on_gpu.cpu(), rtol=1e-6, atol=1e-12)
