"""Measurement noise as composable, seeded transforms of response tensors (Tables 1 and 2).

Every draw is made on the device of the generator that is passed and then moved to the
responses' device, so one generator gives the same noise whether the responses are on the CPU,
a GPU or any other device; the output keeps the responses' device and dtype. Without a
generator, the responses' own device's default generator draws.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import torch
from torch import Tensor

from torchreal.sim.dominant import deprecated_station_window

__all__ = [
    "ComposeNoise",
    "GaussianNoise",
    "NoiseTransform",
    "ProportionalNoise",
    "RandomNoise",
    "seeded_generator",
    "snr",
]


def seeded_generator(sequence: np.random.SeedSequence) -> torch.Generator:
    """A torch generator seeded from ``sequence`` (63 bits of its state): one noise stream."""
    state = sequence.generate_state(1, np.uint64)[0]
    return torch.Generator().manual_seed(int(state) & (2**63 - 1))


def _rms(x: Tensor, dim: int = -1) -> Tensor:
    return x.pow(2).mean(dim=dim, keepdim=True).sqrt()


def snr(clean: Tensor, noisy: Tensor) -> Tensor:
    """Signal-to-noise ratio rms(clean) / rms(noisy - clean) over the last dimension, (...)."""
    return (_rms(clean) / _rms(noisy - clean)).squeeze(-1)


def local_rms(x: Tensor, window_samples: int) -> Tensor:
    """Centred moving rms of ``x`` (..., T) over ``window_samples`` samples (fewer at the ends).

    (A ``window`` in torchreal is in seconds; a count of samples is ``window_samples``.)
    """
    window = int(window_samples)
    if window < 1:
        raise ValueError(f"window_samples must be a positive number, received {window_samples}")
    power = torch.nn.functional.pad(x.pow(2).cumsum(-1), (1, 0))
    t = torch.arange(x.shape[-1], device=x.device)
    lo = (t - window // 2).clamp(min=0)
    hi = (t + (window - window // 2)).clamp(max=x.shape[-1])
    return ((power[..., hi] - power[..., lo]) / (hi - lo).to(x.dtype)).clamp(min=0).sqrt()


def _draw_device(generator: torch.Generator | None, x: Tensor) -> torch.device:
    """Where the draws for ``x`` are made: on ``generator``'s device, else on ``x``'s."""
    return x.device if generator is None else generator.device


class NoiseTransform:
    """A transform ``noise(x, generator=None) -> x + noise`` of responses (..., T)."""

    def std(self, x: Tensor) -> Tensor:
        """The noise's standard deviation for signals ``x``, broadcastable to ``x``."""
        raise NotImplementedError

    def __call__(self, x: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """Return ``x`` plus a fresh draw of the noise (from ``generator`` when given).

        Args:
            x: (..., T) floating-point responses, on any device.
            generator: the noise stream; the draw is made on its device and moved to ``x``'s.

        Returns:
            (..., T) noisy responses, on ``x``'s device, in ``x``'s dtype.
        """
        if not torch.is_floating_point(x):
            raise TypeError(f"noise needs a floating-point tensor, got {x.dtype}")
        device = _draw_device(generator, x)
        draw = torch.randn(x.shape, generator=generator, dtype=x.dtype, device=device)
        return x + self.std(x) * draw.to(x.device)


class GaussianNoise(NoiseTransform):
    """White Gaussian noise of a fixed standard deviation (the paper's Table 1).

    Give exactly one of:

    Args:
        std: the standard deviation, in the response's unit (rad/s^2 for the station).
        snr: a signal-to-noise ratio, rms(signal) / rms(noise): each signal gets
            ``std = rms(signal) / snr``, its rms over the whole record.
    """

    def __init__(self, std: float | None = None, snr: float | None = None) -> None:
        if (std is None) == (snr is None):
            raise ValueError("give exactly one of std and snr")
        if std is not None and not std >= 0:
            raise ValueError(f"std must be non-negative, got {std}")
        if snr is not None and not snr > 0:
            raise ValueError(f"snr must be positive, got {snr}")
        self.fixed_std, self.snr = std, snr

    def std(self, x: Tensor) -> Tensor:  # noqa: D102
        if self.snr is None:
            return torch.full_like(x[..., :1], float(self.fixed_std or 0.0))
        return _rms(x) / self.snr

    def __repr__(self) -> str:
        return f"GaussianNoise(std={self.fixed_std}, snr={self.snr})"


class ProportionalNoise(NoiseTransform):
    r"""Gaussian noise whose standard deviation follows the signal's envelope (Table 2).

    .. math:: \sigma(t) = \max(\text{level} \cdot \operatorname{rms}_w(a)(t),\ \text{floor}),

    with :math:`\operatorname{rms}_w` the centred moving rms over ``window_samples`` samples,
    the model's feature window in samples, ``round(window / dt)``
    (``LogPowerDecay.window_samples``;
    two periods of the structure's dominant mode by default, :func:`torchreal.sim.default_window`):
    as the signal decays the noise falls with it, down to the floor, the paper's minimum noise
    level (MNL).

    Args:
        level: noise rms as a fraction of the signal's local rms (0.1 for 10 %).
        floor: the minimum noise level, in the response's unit.
        window_samples: samples of the moving rms; required (it belongs to the structure).
        window: 0.2's name of ``window_samples`` (a count of samples), deprecated: a
            ``window`` elsewhere in torchreal is in seconds.

    Raises:
        TypeError: neither ``window_samples`` nor ``window`` given.
        ValueError: a negative ``level`` or ``floor``, or a window under one sample.
    """

    def __init__(
        self,
        level: float,
        floor: float,
        window_samples: int | None = None,
        *,
        window: int | None = None,
    ) -> None:
        if not level >= 0 or not floor >= 0:
            raise ValueError(f"level and floor must be non-negative, got {level=}, {floor=}")
        if window is not None:
            warnings.warn(
                "ProportionalNoise(window=) is deprecated and goes in torchreal 0.4: it counts "
                "samples, so it is spelled window_samples",
                DeprecationWarning,
                stacklevel=2,
            )
            if window_samples is not None and window_samples != window:
                raise TypeError(
                    f"ProportionalNoise got window_samples={window_samples!r} and 0.2's "
                    f"window={window!r}: give window_samples alone"
                )
            window_samples = window
        if window_samples is None:
            station_window, station_dt = deprecated_station_window()
            window_samples = round(station_window / station_dt)
            warnings.warn(
                "ProportionalNoise without window_samples is deprecated and the default goes in "
                f"torchreal 0.4: the station's {window_samples} samples are "
                "assumed for now. Pass the model's feature window over dt "
                "(LogPowerDecay.window_samples, or round(window / dt) with window = "
                "torchreal.sim.default_window(structure))",
                DeprecationWarning,
                stacklevel=2,
            )
        if (
            isinstance(window_samples, bool)
            or not isinstance(window_samples, int | float | np.integer | np.floating)
            or not math.isfinite(window_samples)
            or int(window_samples) != window_samples
        ):
            raise ValueError(f"window_samples must be an integer, received {window_samples!r}")
        if window_samples < 1:
            raise ValueError(f"window_samples must be at least 1, received {window_samples!r}")
        self.level, self.floor = float(level), float(floor)
        self.window_samples = int(window_samples)

    @property
    def window(self) -> int:
        """0.2's name of :attr:`window_samples` (deprecated)."""
        warnings.warn(
            "ProportionalNoise.window is deprecated and goes in torchreal 0.4: use window_samples",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.window_samples

    def std(self, x: Tensor) -> Tensor:  # noqa: D102
        return (self.level * local_rms(x, self.window_samples)).clamp(min=self.floor)

    def __repr__(self) -> str:
        return (
            f"ProportionalNoise(level={self.level}, floor={self.floor}, "
            f"window_samples={self.window_samples})"
        )


class ComposeNoise(NoiseTransform):
    """Apply several noise transforms in turn, each to the output of the one before."""

    def __init__(self, *transforms: NoiseTransform) -> None:
        self.transforms = transforms

    def __call__(self, x: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """Apply each transform in order."""
        for transform in self.transforms:
            x = transform(x, generator)
        return x

    def __repr__(self) -> str:
        return f"ComposeNoise{self.transforms}"


class RandomNoise(NoiseTransform):
    """Each signal gets one of ``transforms``, picked uniformly at random per signal.

    For training on a mixture of noise levels; ``GaussianNoise(std=0.0)`` stands for clean.
    """

    def __init__(self, *transforms: NoiseTransform) -> None:
        if not transforms:
            raise ValueError("RandomNoise needs at least one transform")
        self.transforms = transforms

    def __call__(self, x: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """Apply a randomly chosen transform to each signal (row) of ``x`` (..., T)."""
        rows = x.reshape(-1, x.shape[-1])
        device = _draw_device(generator, x)
        count = len(self.transforms)
        choice = torch.randint(count, (rows.shape[0],), generator=generator, device=device)
        out = rows.clone()
        for k, transform in enumerate(self.transforms):
            # The indices are found where the choice was drawn, then moved: the responses'
            # device may hold no values to find them from (meta).
            pick = (choice == k).nonzero().flatten().to(rows.device)
            if pick.numel():
                out[pick] = transform(rows[pick], generator)
        return out.reshape(x.shape)

    def __repr__(self) -> str:
        return f"RandomNoise{self.transforms}"
