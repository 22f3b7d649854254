"""Fit a whole realization classifier to labelled responses: features, Fisher, exemplars."""

from __future__ import annotations

import copy

import torch
from torch import Tensor

from torchreal.features.log_power_decay import LogPowerDecay, _deprecated_window
from torchreal.nn.classifier import RealizationClassifier
from torchreal.nn.exemplars import init_exemplars
from torchreal.nn.fisher import FisherProjection
from torchreal.nn.hamming import HammingSimilarity
from torchreal.nn.maxnet import MaxNet

__all__ = ["fit_classifier"]


def fit_classifier(
    responses: Tensor,
    labels: Tensor,
    *,
    exemplars_per_class: int = 4,
    num_components: int | None = None,
    shrinkage: float = 0.0,
    num_classes: int | None = None,
    features: LogPowerDecay | None = None,
    noise: float = 0.01,
    generator: torch.Generator | None = None,
) -> RealizationClassifier:
    """A classifier ready for LVQ training, fit to responses (N, T) with classes (N,).

    The log-power decay features of the responses fit the frozen Fisher projection
    (:meth:`FisherProjection.fit`, ``shrinkage`` of the within-class scatter), and the projected
    features give the initial exemplars, class means plus ``noise`` (:func:`init_exemplars`).
    Train the exemplars afterwards with :class:`torchreal.optim.LVQ`.

    Args:
        responses: (N, T) training responses.
        labels: (N,) int64 classes.
        exemplars_per_class: exemplars per class in the Hamming layer.
        num_components: Fisher components m; default classes - 1.
        shrinkage: Fisher shrinkage in [0, 1]; 0 is the paper's plain form.
        num_classes: C; default ``labels.max() + 1``.
        features: the feature extractor, with the structure's window
            (``LogPowerDecay(dt=structure.dt, window=torchreal.sim.default_window(structure))``).
            The classifier gets a copy whose ``num_samples`` is T, the training record length:
            the input contract of the fitted model. ``None`` (deprecated, goes in 0.4) warns
            and takes ``LogPowerDecay`` with the station's 1.36 s window.
        noise: spread of the initial exemplars, in feature standard deviations.
        generator: source of that noise.
    """
    length = int(responses.shape[-1])
    if features is None:
        features = LogPowerDecay(window=_deprecated_window("fit_classifier", stacklevel=2))
    else:
        features = copy.deepcopy(features)
    if features.num_samples is None:
        features.num_samples = length  # the record this classifier is fitted on
    elif features.num_samples != length:
        raise ValueError(
            f"responses must have features.num_samples = {features.num_samples} samples, "
            f"received shape {list(responses.shape)}"
        )
    extracted = features(responses)
    projection = FisherProjection().fit(
        extracted,
        labels,
        num_components=num_components,
        shrinkage=shrinkage,
        num_classes=num_classes,
    )
    exemplars, exemplar_labels = init_exemplars(
        projection(extracted),
        labels,
        exemplars_per_class,
        num_classes=num_classes,
        noise=noise,
        generator=generator,
    )
    similarity = HammingSimilarity(exemplars, exemplar_labels, num_classes=num_classes)
    return RealizationClassifier(features, projection, similarity, MaxNet())
