"""The training copies' nuisances: gain, offset, late trigger and frequency scale."""

import numpy as np
import pytest
import torch

from torchreal.data import GaussianNoise
from torchreal.data.augment import RecordAugmentation
from torchreal.features import log_power_features
from torchreal.sim import StructureDescription, default_window

DT = 0.01


def _waves(dtype=torch.float64):
    t = DT * torch.arange(1000, dtype=dtype)
    return torch.stack([torch.exp(-0.1 * t) * torch.sin(2 * torch.pi * f * t) for f in (0.7, 1.3)])


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_each_nuisance_does_what_it_says(dtype):
    x = _waves(dtype)
    generator = torch.Generator().manual_seed(0)
    assert torch.equal(RecordAugmentation(dt=DT)(x, generator), x)  # the identity
    gained = RecordAugmentation(dt=DT, gain=[0.9, 1.1])(x, generator)
    ratio = gained[:, 1:] / x[:, 1:]  # x(0) = 0
    assert torch.allclose(ratio, ratio[:, 100:101], atol=1e-5)  # one gain per response
    assert ((ratio[:, 100] >= 0.9) & (ratio[:, 100] <= 1.1)).all()
    assert ratio[0, 100] != ratio[1, 100]
    late = RecordAugmentation(dt=DT, shift=0.05)(x, generator)
    torch.testing.assert_close(late[:, :-5], x[:, 5:])
    assert torch.equal(late[:, -5:], x[:, -1:].expand(-1, 5))  # the last sample holds
    offset = RecordAugmentation(dt=DT, offset=0.1)(x, generator)
    rms = x.pow(2).mean(-1, keepdim=True).sqrt()
    torch.testing.assert_close(offset - x, (0.1 * rms).expand_as(x))
    scaled = RecordAugmentation(dt=DT, frequency=1.02)(x, generator)
    t = DT * torch.arange(1000, dtype=torch.float64)
    exact = torch.stack(
        [torch.exp(-0.102 * t) * torch.sin(2 * torch.pi * f * 1.02 * t) for f in (0.7, 1.3)]
    )
    # Linear between samples: (2 pi f dt)^2 / 8 of the amplitude, at most 1e-3 here.
    assert (scaled[:, :980].double() - exact[:, :980]).abs().max() < 1e-3
    assert scaled.dtype == dtype


def test_the_draws_follow_the_generator_and_the_noise_comes_after():
    x = _waves()
    augment = RecordAugmentation(GaussianNoise(snr=30.0), dt=DT, gain=[0.5, 2.0], shift=[0, 0.1])
    first = augment(x, torch.Generator().manual_seed(3))
    again = augment(x, torch.Generator().manual_seed(3))
    assert torch.equal(first, again)
    assert not torch.equal(first, augment(x, torch.Generator().manual_seed(4)))
    clean = augment.nuisances(x, torch.Generator().manual_seed(3))
    noise = first - clean
    # The noise is the inner noise's, at SNR 30 of the augmented response.
    expected = clean.pow(2).mean(-1).sqrt() / 30
    torch.testing.assert_close(noise.std(-1), expected, rtol=0.1, atol=0)
    assert augment.to_dict() == {
        "gain": [0.5, 2.0],
        "offset": [0.0, 0.0],
        "shift": [0.0, 0.1],
        "frequency": [1.0, 1.0],
    }
    assert RecordAugmentation.from_config(augment.to_dict(), dt=DT).to_dict() == augment.to_dict()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"gain": [1.1, 0.9]}, r"augment.gain must be finite with low <= high"),
        ({"gain": [0.0, 1.0]}, r"augment.gain must be positive"),
        ({"frequency": "1.02"}, r"augment.frequency must be \[low, high\]"),
        ({"shift": [0.0, 10.0]}, r"augment.shift \[0.0, 10.0\] s reaches past the record"),
        ({"mass": 1.02}, r"augment has unknown keys \['mass'\]"),
        ({"stiffness": [0.0, 1.0]}, r"augment.stiffness must be positive"),
    ],
)
def test_bad_ranges_are_refused_by_name(options, message):
    with pytest.raises(ValueError, match=message):
        RecordAugmentation.from_config(options, dt=DT).nuisances(_waves())


@pytest.mark.parametrize(
    "config", [{"station": {"duration": 8.0}}, {"appendage": {"duration": 10.0}}]
)
def test_a_gain_shifts_the_log_power_features_of_either_structure(config):
    """What the first stage sees of a gain: log q moves by 2 log g at every point."""
    structure = StructureDescription.from_config(config).build(nthread=1)
    response = torch.from_numpy(
        np.atleast_2d(
            structure.simulate(structure.parameter_space.sample(1, np.random.default_rng(0)))
        )
    )
    window = default_window(structure)
    augment = RecordAugmentation(dt=structure.dt, gain=1.1)
    before = log_power_features(response, dt=structure.dt, window=window)
    after = log_power_features(augment(response), dt=structure.dt, window=window)
    np.testing.assert_allclose(np.asarray(after) - np.asarray(before), 2 * np.log(1.1), atol=1e-9)
