r"""The record's leading waveform components, beside its log-power decay (issue 16).

The log-power decay (eqs. 15-16) keeps how a response's power falls and drops its phase: two
patterns whose envelopes decay alike are hard to tell from it, and at low SNR the log of a
noisy power is a biased, non-Gaussian reading of it. The Bayes decision weighs the waveform
itself, and the training responses span few directions of it: their leading principal
components. :class:`WaveformComponents` is a frozen linear layer onto them,

.. math::

    c = B\,(x - \bar x) / s,

with :math:`\bar x` the training responses' mean, B their r leading principal directions
(orthonormal rows) and s their rms. White noise of std :math:`\sigma` on the record stays white
on c, of std :math:`\sigma / s`, so the components are as good a reading of the waveform at
SNR 7.5 as at SNR 100, only noisier. The classifier appends them to the log-power features
ahead of the Fisher projection (:class:`~torchreal.nn.RealizationClassifier`'s ``waveform``):
the layers that classify stay the paper's.
"""

import torch
from torch import Tensor, nn

__all__ = ["WaveformComponents"]


class WaveformComponents(nn.Module):
    """Frozen projection of responses onto the training responses' leading principal directions.

    Called with the responses and their log-power features, it returns both side by side, so
    that it sits between the features and the projection of a classifier.

    Shape:
        - Input: ``(..., T)`` responses and ``(..., d)`` their features.
        - Output: ``(..., d + r)``: the features, then the r components.

    Args:
        mean: ``(T,)`` the training responses' mean.
        basis: ``(r, T)`` their leading principal directions, orthonormal rows.
        scale: their rms, the unit of the components; positive.

    Raises:
        ValueError: shapes that do not match, a non-positive or non-finite ``scale``.
    """

    mean: Tensor
    basis: Tensor
    scale: Tensor

    def __init__(self, mean: Tensor, basis: Tensor, scale: float | Tensor) -> None:
        super().__init__()
        if mean.dim() != 1 or basis.dim() != 2 or basis.shape[1] != mean.shape[0]:
            raise ValueError(
                f"mean must have shape (T,) and basis (r, T), received shapes "
                f"{list(mean.shape)} and {list(basis.shape)}"
            )
        value = float(scale)
        if not (value > 0.0 and value < float("inf")):
            raise ValueError(f"scale must be positive and finite, received {value!r}")
        # Compact row-major copies: an SVD's directions come in column-major storage, which
        # torch.export.save would store as a slice of a larger tensor.
        compact = torch.contiguous_format
        self.register_buffer("mean", mean.detach().clone(memory_format=compact))
        self.register_buffer("basis", basis.detach().to(mean.dtype).clone(memory_format=compact))
        self.register_buffer("scale", torch.tensor(value, dtype=mean.dtype))

    @classmethod
    def fit(cls, responses: Tensor, num_components: int) -> "WaveformComponents":
        """The leading ``num_components`` principal directions of clean ``responses`` ``(N, T)``.

        Computed in float64 (a singular value decomposition of the centred responses); the
        buffers take the responses' dtype. Fewer directions are kept where the responses span
        fewer (at most N - 1, and only those of nonzero variance).

        Raises:
            ValueError: ``responses`` not ``(N, T)`` with N >= 2, not finite, or
                ``num_components`` < 1.
        """
        if isinstance(num_components, bool) or int(num_components) != num_components:
            raise ValueError(f"num_components must be an integer, received {num_components!r}")
        if num_components < 1:
            raise ValueError(f"num_components must be at least 1, received {num_components}")
        if responses.dim() != 2 or responses.shape[0] < 2:
            raise ValueError(
                f"responses must have shape (N, T) with N >= 2, received shape "
                f"{list(responses.shape)}"
            )
        if not bool(torch.isfinite(responses).all()):
            raise ValueError("responses must be finite")
        data = responses.double()
        mean = data.mean(dim=0)
        _, values, directions = torch.linalg.svd(data - mean, full_matrices=False)
        if float(values[0]) == 0.0:
            raise ValueError("responses must vary: every response is the same")
        kept = int((values > values[0] * 1e-12).sum())
        rows = min(int(num_components), kept)
        rms = float(data.pow(2).mean().sqrt())
        dtype = responses.dtype
        return cls(mean.to(dtype), directions[:rows].to(dtype), rms)

    @property
    def num_components(self) -> int:
        """r, the components appended."""
        return int(self.basis.shape[0])

    def components(self, responses: Tensor) -> Tensor:
        """The components ``(..., r)`` of ``responses`` ``(..., T)``."""
        return ((responses - self.mean) @ self.basis.T) / self.scale

    def forward(self, responses: Tensor, features: Tensor) -> Tensor:
        """``features`` ``(..., d)`` with the components of ``responses`` appended."""
        return torch.cat([features, self.components(responses)], dim=-1)

    def extra_repr(self) -> str:
        """Options shown in the module's ``repr``."""
        return f"num_samples={self.mean.shape[0]}, num_components={self.num_components}"


class NoWaveform(nn.Module):
    """The classifier's stand-in without waveform components: the features as they are."""

    def forward(self, responses: Tensor, features: Tensor) -> Tensor:
        """``features`` unchanged (``responses`` unused)."""
        return features
