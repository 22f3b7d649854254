r"""Training copies with the nuisances of a measured record: gain, offset, late trigger, scale.

A first stage meant for records measured on hardware sees, during training, what
:func:`~torchreal.inference.refine` fits as nuisances (:mod:`torchreal.inference.nuisance`):

.. math::
    \tilde x(t_i) = g\,x(s\,t_i + \tau) + u\,\operatorname{rms}(x),

each of g, u, :math:`\tau` and s drawn uniformly over its range, per response, then the
training noise added. x between its samples is linear; past its end the last sample holds (a
trigger late by :math:`\tau` loses the record's last :math:`\tau` seconds).

A fifth nuisance, ``stiffness``, is no transform of a record: a structure whose springs are a
few per cent off decays at the damping's own rate while its modes move, which no time scale of
the record gives. Its range names the scales the training patterns are simulated again at
(:func:`stiffness_scales`: the range's ends and middle, the structure as built kept), with
the springs of the config's model-error group (``model_error``), or every spring, scaled
(:func:`torchreal.training.protocol.stiffness_augmented`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import Tensor

from torchreal.data.noise import NoiseTransform, _draw_device

__all__ = ["RECORD_NUISANCES", "RecordAugmentation", "augment_ranges", "stiffness_scales"]

RECORD_NUISANCES = ("gain", "offset", "shift", "frequency")
"""The nuisances a record's transform adds; ``stiffness`` is simulated (see the module)."""


def _range(name: str, value: Any, *, positive: bool) -> tuple[float, float]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = (value, value)
    if (
        not isinstance(value, Sequence)
        or isinstance(value, str)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise ValueError(f"augment.{name} must be [low, high], received {value!r}")
    low, high = (float(v) for v in value)
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise ValueError(f"augment.{name} must be finite with low <= high, received {value!r}")
    if positive and low <= 0:
        raise ValueError(f"augment.{name} must be positive, received {value!r}")
    return low, high


def augment_ranges(options: Mapping[str, Any]) -> dict[str, list[float]]:
    """A config's ``augment`` mapping, checked, as ``[low, high]`` of every nuisance.

    Raises:
        ValueError: not a mapping, an unknown key, or a bad range (named ``augment.KEY``).
    """
    if not isinstance(options, Mapping):
        raise ValueError(f"augment must be a mapping, received {options!r}")
    # No nuisance at all: a gain and frequency and stiffness scale of 1, no offset, no shift.
    defaults = {"gain": 1.0, "offset": 0.0, "shift": 0.0, "frequency": 1.0, "stiffness": 1.0}
    unknown = set(options) - set(defaults)
    if unknown:
        raise ValueError(
            f"augment has unknown keys {sorted(unknown)}; known: {', '.join(sorted(defaults))}"
        )
    return {
        name: list(_range(name, options.get(name, default), positive=name in _POSITIVE))
        for name, default in defaults.items()
    }


_POSITIVE = ("gain", "frequency", "stiffness")


def stiffness_scales(options: Mapping[str, Any] | None) -> tuple[float, ...]:
    """The springs' scales a config's ``augment.stiffness`` re-simulates the training set at.

    The range's low end, middle and high end, without 1 (the training set as simulated is
    kept); none without a stiffness range.

    Example:
        >>> stiffness_scales({"stiffness": [0.96, 1.04]})
        (0.96, 1.04)
        >>> stiffness_scales({"stiffness": [1.0, 1.04]})
        (1.02, 1.04)
    """
    if not options:
        return ()
    low, high = augment_ranges(options)["stiffness"]
    scales = sorted({round(v, 12) for v in (low, 0.5 * (low + high), high)} - {1.0})
    return tuple(float(v) for v in scales)


class RecordAugmentation(NoiseTransform):
    r"""Nuisances drawn per response, then ``noise`` (any :class:`NoiseTransform`) added.

    Args:
        noise: the noise added after the nuisances; None: none.
        dt: the responses' sampling interval, s.
        gain: ``[low, high]`` of the sensor's gain g (default 1).
        offset: ``[low, high]`` of the offset u, a fraction of each response's rms (default 0).
        shift: ``[low, high]`` of the trigger's delay :math:`\tau`, s (default 0; above 0 the
            record starts after the release).
        frequency: ``[low, high]`` of the frequency scale s (default 1).

    Raises:
        ValueError: a range that is not ``[low, high]`` of finite numbers, a gain or frequency
            not above 0, or a shift beyond the record.
    """

    def __init__(
        self,
        noise: NoiseTransform | None = None,
        *,
        dt: float,
        gain: Sequence[float] | float = 1.0,
        offset: Sequence[float] | float = 0.0,
        shift: Sequence[float] | float = 0.0,
        frequency: Sequence[float] | float = 1.0,
    ) -> None:
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number, received {dt!r}")
        self.noise, self.dt = noise, float(dt)
        self.gain = _range("gain", gain, positive=True)
        self.offset = _range("offset", offset, positive=False)
        self.shift = _range("shift", shift, positive=False)
        self.frequency = _range("frequency", frequency, positive=True)

    @classmethod
    def from_config(
        cls, options: Mapping[str, Any], *, dt: float, noise: NoiseTransform | None = None
    ) -> RecordAugmentation:
        """From a config's ``augment`` mapping; its ``stiffness`` is simulated, not drawn here."""
        ranges = augment_ranges(options)
        return cls(noise, dt=dt, **{name: ranges[name] for name in RECORD_NUISANCES})

    def to_dict(self) -> dict[str, list[float]]:
        """The ranges, JSON-ready (the model directory records them)."""
        return {
            "gain": list(self.gain),
            "offset": list(self.offset),
            "shift": list(self.shift),
            "frequency": list(self.frequency),
        }

    def std(self, x: Tensor) -> Tensor:  # noqa: D102
        return self.noise.std(x) if self.noise is not None else torch.zeros_like(x[..., :1])

    def nuisances(self, x: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """(..., T) responses -> (..., T) with a fresh draw of the nuisances, no noise."""
        if not torch.is_floating_point(x):
            raise TypeError(f"augmentation needs a floating-point tensor, got {x.dtype}")
        count = x.shape[-1]
        if self.shift[1] >= count * self.dt or -self.shift[0] >= count * self.dt:
            raise ValueError(f"augment.shift {list(self.shift)} s reaches past the record")
        device = _draw_device(generator, x)
        draws = torch.rand((*x.shape[:-1], 4), generator=generator, dtype=x.dtype, device=device)
        draws = draws.to(x.device)
        ranges = torch.tensor(
            [self.gain, self.offset, self.shift, self.frequency], dtype=x.dtype, device=x.device
        )
        values = ranges[:, 0] + draws * (ranges[:, 1] - ranges[:, 0])
        gain, offset, shift, frequency = values.unbind(-1)
        t = torch.arange(count, dtype=x.dtype, device=x.device)
        # Where each sample of the record falls in the response, in samples.
        at = (frequency[..., None] * t + shift[..., None] / self.dt).clamp(0, count - 1)
        below = at.floor().long().clamp(max=count - 2) if count > 1 else at.long()
        weight = at - below
        left = x.gather(-1, below)
        right = x.gather(-1, (below + 1).clamp(max=count - 1))
        moved = left + weight * (right - left)
        rms = x.pow(2).mean(dim=-1, keepdim=True).sqrt()
        return gain[..., None] * moved + offset[..., None] * rms

    def __call__(self, x: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """``x`` with a fresh draw of the nuisances, then of the noise.

        Args:
            x: (..., T) floating-point responses, on any device.
            generator: the stream of the draws; they are made on its device.

        Returns:
            (..., T), on ``x``'s device, in its dtype.
        """
        moved = self.nuisances(x, generator)
        return moved if self.noise is None else self.noise(moved, generator)

    def __repr__(self) -> str:
        ranges = ", ".join(f"{k}={v}" for k, v in self.to_dict().items())
        return f"RecordAugmentation({self.noise!r}, dt={self.dt}, {ranges})"
