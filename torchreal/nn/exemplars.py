"""Initial exemplars for the Hamming layer: class means plus small noise (section II.C)."""

from __future__ import annotations

import torch
from torch import Tensor

from torchreal.nn.fisher import _check_labels

__all__ = ["init_exemplars"]


def init_exemplars(
    features: Tensor,
    labels: Tensor,
    exemplars_per_class: int,
    *,
    num_classes: int | None = None,
    noise: float = 0.01,
    generator: torch.Generator | None = None,
) -> tuple[Tensor, Tensor]:
    r"""Exemplars set to the mean feature vector of their class with small additive noise.

    .. math::

        Q_{c,k} = M_c + \nu\, \sigma \odot z_{c,k}, \qquad z_{c,k} \sim \mathcal N(0, I),

    where :math:`M_c` is the class mean, :math:`\sigma` the per-feature standard deviation of all
    of ``features`` (population form) and :math:`\nu` = ``noise``. The noise separates the
    exemplars of one class so the LVQ rule can spread them over the class region; scaling it by
    :math:`\sigma` makes ``noise`` dimensionless.

    Args:
        features: ``(N, m)`` projected training features.
        labels: ``(N,)`` int64 classes; every class in ``[0, C)`` needs a sample.
        exemplars_per_class: k >= 1.
        num_classes: C; ``None`` for ``labels.max() + 1``.
        noise: :math:`\nu >= 0`, the noise in units of the feature standard deviation.
        generator: source of the noise, for reproducibility.

    Returns:
        tuple[Tensor, Tensor]: ``exemplars`` ``(C k, m)`` in the dtype and on the device of
        ``features``, class-major (the k exemplars of class 0 first), and ``exemplar_labels``
        ``(C k,)`` int64.

    Example:
        >>> x = torch.tensor([[0.0, 0.0], [2.0, 2.0], [10.0, 10.0]])
        >>> q, ql = init_exemplars(x, torch.tensor([0, 0, 1]), 2, noise=0.0)
        >>> q.tolist(), ql.tolist()
        ([[1.0, 1.0], [1.0, 1.0], [10.0, 10.0], [10.0, 10.0]], [0, 0, 1, 1])
    """
    c = _check_labels(features, labels, num_classes)
    if exemplars_per_class < 1:
        raise ValueError(f"exemplars_per_class must be >= 1, received {exemplars_per_class}")
    if not noise >= 0.0:
        raise ValueError(f"noise must be >= 0, received {noise}")
    counts = torch.bincount(labels, minlength=c).to(features.dtype)
    means = torch.zeros(c, features.shape[1], dtype=features.dtype, device=features.device)
    means.index_add_(0, labels, features)
    means = means / counts[:, None]
    exemplar_labels = torch.arange(c, device=features.device).repeat_interleave(exemplars_per_class)
    sigma = features.std(dim=0, correction=0)
    z = torch.randn(
        exemplar_labels.shape[0],
        features.shape[1],
        generator=generator,
        dtype=features.dtype,
        device=features.device,
    )
    return means[exemplar_labels] + noise * sigma * z, exemplar_labels
