"""Fit a whole realization classifier to labelled responses: features, Fisher, exemplars."""

from __future__ import annotations

import copy

import torch
from torch import Tensor

from torchreal.features.log_power_decay import LogPowerDecay, _deprecated_window
from torchreal.features.waveform import WaveformComponents
from torchreal.nn.classifier import RealizationClassifier
from torchreal.nn.exemplars import init_exemplars
from torchreal.nn.fisher import FisherProjection
from torchreal.nn.hamming import HammingSimilarity
from torchreal.nn.maxnet import MaxNet
from torchreal.nn.regression import DEFAULT_RIDGE, FeatureCentring, PatternRegression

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
    subclasses: Tensor | None = None,
    targets: Tensor | None = None,
    grid: tuple[Tensor, Tensor] | None = None,
    degree: int = 3,
    ridge: float = DEFAULT_RIDGE,
    waveform: WaveformComponents | None = None,
) -> RealizationClassifier:
    """A classifier ready for LVQ training, fit to responses (N, T) with classes (N,).

    The log-power decay features of the responses fit the frozen Fisher projection
    (:meth:`FisherProjection.fit`, ``shrinkage`` of the within-class scatter), and the projected
    features give the initial exemplars, class means plus ``noise`` (:func:`init_exemplars`).
    Train the exemplars afterwards with :class:`torchreal.optim.LVQ`.

    With ``subclasses``, finer labels inside the classes (each subclass in one class: the
    cells of :func:`torchreal.patterns.grid_cells`), the projection separates the subclasses
    (m up to S - 1) and ``exemplars_per_class`` exemplars start at each subclass's mean, each
    labelled by its subclass's class: the layers are the same, with more directions and more
    exemplars where a class is large or oddly shaped.

    With ``targets``, each response's knot values in the space's unit coordinates, a
    :class:`~torchreal.nn.PatternRegression` of degree ``degree`` (ridge ``ridge``) is fit to
    read them off the projected features (of the features less their mean, for float32's
    sake: :class:`~torchreal.nn.FeatureCentring`), and the exemplars are ``grid``'s points, each
    labelled by its class (:func:`torchreal.patterns.grid_exemplars`: nearest-exemplar
    assignment there is the partition's boxes exactly); ``exemplars_per_class`` and ``noise``
    are then unused.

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
        subclasses: (N,) int64 subclass of each response, in ``[0, S)``, every subclass
            holding responses of one class only; ``None`` fits on the classes.
        targets: (N, K) knot values of each response in unit coordinates: fit a regression.
        grid: with ``targets``, ``(points (E, K), classes (E,) int64)``, the exemplars.
        degree: the regression's polynomial degree.
        ridge: the regression's relative ridge.
        waveform: the record's waveform components to append to its features
            (:class:`~torchreal.features.WaveformComponents`, fit on the clean training
            responses); the projection is then fit on both. ``None``: the
            log-power features alone, the paper's.

    Raises:
        ValueError: ``subclasses`` of another shape than ``labels``, or a subclass that holds
            responses of two classes; ``targets`` without ``grid``, or either of the wrong
            shape.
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
    if waveform is not None:
        waveform = copy.deepcopy(waveform)
        extracted = waveform(responses, extracted)
    fit_labels, fit_classes, parents = labels, num_classes, None
    if subclasses is not None:
        parents = _subclass_parents(subclasses, labels)
        fit_labels, fit_classes = subclasses, int(parents.numel())
    projection = FisherProjection().fit(
        extracted,
        fit_labels,
        num_components=num_components,
        shrinkage=shrinkage,
        num_classes=fit_classes,
    )
    if targets is not None:
        centring = FeatureCentring(extracted.mean(dim=0))
        regression, exemplars, exemplar_labels = _regression(
            projection(centring(extracted)), targets, grid, degree, ridge
        )
        similarity = HammingSimilarity(exemplars, exemplar_labels, num_classes=num_classes)
        return RealizationClassifier(
            features, projection, similarity, MaxNet(), regression, centring, waveform
        )
    exemplars, exemplar_labels = init_exemplars(
        projection(extracted),
        fit_labels,
        exemplars_per_class,
        num_classes=fit_classes,
        noise=noise,
        generator=generator,
    )
    if parents is not None:
        exemplar_labels = parents[exemplar_labels]
    similarity = HammingSimilarity(exemplars, exemplar_labels, num_classes=num_classes)
    return RealizationClassifier(features, projection, similarity, MaxNet(), waveform=waveform)


def _regression(
    projected: Tensor,
    targets: Tensor,
    grid: tuple[Tensor, Tensor] | None,
    degree: int,
    ridge: float,
) -> tuple[PatternRegression, Tensor, Tensor]:
    """The fitted regression and the grid's exemplars, in the projection's dtype."""
    if grid is None:
        raise ValueError("targets need grid, the exemplars in the knot values' space")
    points, classes = grid
    if targets.dim() != 2 or targets.shape[0] != projected.shape[0]:
        raise ValueError(
            f"targets must have shape ({projected.shape[0]}, K), one row per response, "
            f"received shape {list(targets.shape)}"
        )
    if (
        points.dim() != 2
        or points.shape[1] != targets.shape[1]
        or classes.shape != points[:, 0].shape
    ):
        raise ValueError(
            f"grid must be points (E, {targets.shape[1]}) and classes (E,), received shapes "
            f"{list(points.shape)} and {list(classes.shape)}"
        )
    regression = PatternRegression(projected.shape[1], targets.shape[1], degree)
    regression.fit(projected, targets.to(projected.dtype), ridge)
    return regression, points.to(projected.dtype), classes.to(torch.int64)


def _subclass_parents(subclasses: Tensor, labels: Tensor) -> Tensor:
    """(S,) the class of each subclass in ``[0, S)``; every subclass needs a response."""
    if not isinstance(subclasses, Tensor) or subclasses.dtype != torch.int64:
        raise TypeError("subclasses must be an int64 tensor")
    if subclasses.shape != labels.shape:
        raise ValueError(
            f"subclasses must have the labels' shape {list(labels.shape)}, received shape "
            f"{list(subclasses.shape)}"
        )
    if subclasses.numel() == 0 or int(subclasses.min()) < 0:
        raise ValueError("subclasses must be non-empty and >= 0")
    count = int(subclasses.max()) + 1
    parents = torch.full((count,), -1, dtype=torch.int64, device=labels.device)
    parents[subclasses] = labels
    if bool((parents < 0).any()) or not torch.equal(parents[subclasses], labels):
        empty = torch.nonzero(parents < 0).flatten().tolist()
        raise ValueError(
            "every subclass in [0, S) needs responses, all of one class; "
            + (f"subclasses {empty} have none" if empty else "a subclass holds two classes")
        )
    return parents
