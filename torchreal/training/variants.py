"""The job's two variants: fit on clean responses (the paper's way) or on noisy copies of them.

``faithful``: the Fisher projection and the initial exemplars are fit on the clean training
responses, as the paper did. ``noise_aware``: both are fit on noisy copies of them, white noise
at the SNRs of Table 1 (the fixed std is the training set's overall rms over the SNR) and,
optionally, proportional noise as in Table 2, so that the projection ignores the directions the
noise dominates.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch
from torch import Tensor

from torchreal.data.augment import RecordAugmentation
from torchreal.data.noise import GaussianNoise, NoiseTransform, ProportionalNoise, RandomNoise
from torchreal.features import LogPowerDecay, WaveformComponents
from torchreal.nn import RealizationClassifier, fit_classifier
from torchreal.nn.regression import DEFAULT_RIDGE

__all__ = [
    "DEFAULT_SHRINKAGE",
    "DEFAULT_TRAIN_SNRS",
    "VARIANTS",
    "fit_variants",
    "noisy_copies",
    "training_noise",
]

VARIANTS = ("noise_aware", "faithful")
DEFAULT_SHRINKAGE = {"noise_aware": 0.1, "faithful": 1e-3}
"""Fisher shrinkage per variant: the plain form is singular on 256 smooth features from a few
hundred clean samples, hence 1e-3 for the faithful one."""
DEFAULT_TRAIN_SNRS: tuple[float, ...] = (math.inf, 30.0, 15.0, 10.0, 7.5)


def training_noise(
    reference_rms: float,
    snrs: Sequence[float] | None = None,
    levels: Sequence[float] = (),
    floor: float = 1e-4,
    *,
    window_samples: int | None = None,
    augment: Mapping[str, Sequence[float] | float] | None = None,
    dt: float | None = None,
) -> RandomNoise:
    """The noise-aware variant's noise: one setting per copy, clean (SNR inf) included.

    With ``augment``, each setting first adds a measured record's nuisances drawn over the
    ranges it gives (:class:`~torchreal.data.augment.RecordAugmentation`: ``gain``,
    ``offset``, ``shift``, ``frequency``), so that the Fisher projection learns to look past
    them.

    Args:
        reference_rms: the training set's overall rms; white noise at SNR s has std rms / s.
        snrs: white-noise SNRs; default :data:`DEFAULT_TRAIN_SNRS`.
        levels: proportional noise levels (Table 2), each with ``floor``.
        floor: their minimum noise level, in the response's unit.
        window_samples: the proportional noise's moving-rms window, samples: the features'
            (``LogPowerDecay.window_samples``); needed with ``levels``.
        augment: the nuisances' ranges; None: none.
        dt: the responses' sampling interval, s; needed with ``augment``.

    Raises:
        ValueError: ``levels`` without ``window_samples``, ``augment`` without ``dt``, or a
            bad range.
    """
    snrs = DEFAULT_TRAIN_SNRS if snrs is None else tuple(snrs)
    settings: list[NoiseTransform] = [
        GaussianNoise(std=0.0 if math.isinf(s) else reference_rms / s) for s in snrs
    ]
    if levels and window_samples is None:
        raise ValueError(
            f"training_noise: proportional levels {list(levels)} need window_samples, the "
            "features' window in samples"
        )
    settings += [ProportionalNoise(level, floor, window_samples) for level in levels]
    if augment:
        if dt is None:
            raise ValueError("training_noise: augment needs dt, the responses' sampling interval")
        settings = [RecordAugmentation.from_config(augment, dt=dt, noise=s) for s in settings]
    return RandomNoise(*settings)


def noisy_copies(
    responses: Tensor,
    labels: Tensor,
    noise: RandomNoise,
    copies: int,
    generator: torch.Generator,
) -> tuple[Tensor, Tensor]:
    """``copies`` noisy copies of (N, T) responses per noise setting, and their labels.

    Returns:
        ``(x, y)``: (N * copies * settings, T) responses and (N * copies * settings,) labels.
    """
    count = len(noise.transforms) * int(copies)
    return noise(responses.repeat(count, 1), generator), labels.repeat(count)


def fit_variants(
    responses: Tensor,
    labels: Tensor,
    num_classes: int,
    *,
    noise: RandomNoise,
    features: LogPowerDecay | None = None,
    exemplars_per_class: int = 4,
    num_components: int | None = None,
    shrinkage: Mapping[str, float] | None = None,
    copies: int = 4,
    seed: int = 0,
    subclasses: Tensor | None = None,
    targets: Tensor | None = None,
    grid: tuple[Tensor, Tensor] | None = None,
    degree: int = 3,
    ridge: float = DEFAULT_RIDGE,
    waveform_components: int = 0,
) -> dict[str, RealizationClassifier]:
    """Fit both variants' projections and initial exemplars on the training set.

    Args:
        responses: (N, T) clean training responses.
        labels: (N,) int64 classes.
        num_classes: C.
        noise: the noise-aware variant's noise (:func:`training_noise`).
        features: the feature extractor (its record length is set to T if unset).
        exemplars_per_class: exemplars per class.
        num_components: Fisher components m; default C - 1.
        shrinkage: Fisher shrinkage per variant; default :data:`DEFAULT_SHRINKAGE`.
        copies: noisy copies per response and noise setting.
        seed: seed of the copies (``seed``) and of the exemplars' initial spread (``seed + 1``).
        subclasses: (N,) int64 finer labels the projections are fit on, each inside one class
            (:func:`~torchreal.patterns.grid_cells`); ``None`` for the classes.
        targets: (N, K) each response's knot values in unit coordinates: both variants read
            them off the projection (:class:`~torchreal.nn.PatternRegression`, ``degree``,
            ``ridge``) and take ``grid``'s exemplars (:func:`~torchreal.nn.fit_classifier`).
        grid: with ``targets``, the exemplars and their classes
            (:func:`~torchreal.patterns.grid_exemplars`).
        degree: the regression's degree.
        ridge: its relative ridge.
        waveform_components: r > 0 appends the records' r leading waveform components, the
            clean training responses' principal directions
            (:class:`~torchreal.features.WaveformComponents`), to both variants' features;
            0, the paper's log-power features alone.

    Returns:
        ``{"noise_aware": classifier, "faithful": classifier}``, ready for LVQ training.
    """
    shrinkage = {**DEFAULT_SHRINKAGE, **(shrinkage or {})}
    responses = responses.to(torch.float32)
    generator = torch.Generator().manual_seed(seed)
    waveform = None
    if waveform_components:
        waveform = WaveformComponents.fit(responses, waveform_components)
    classifiers = {}
    for variant in VARIANTS:
        sub, aim = subclasses, targets
        if variant == "noise_aware":
            x, y = noisy_copies(responses, labels, noise, copies, generator)
            repeat = y.numel() // labels.numel()  # the copies repeat the responses in order
            if sub is not None:
                sub = sub.repeat(repeat)
            if aim is not None:
                aim = aim.repeat(repeat, 1)
        else:
            x, y = responses, labels
        classifiers[variant] = fit_classifier(
            x,
            y,
            exemplars_per_class=exemplars_per_class,
            num_components=num_components,
            shrinkage=shrinkage[variant],
            num_classes=num_classes,
            features=features,
            generator=torch.Generator().manual_seed(seed + 1),
            subclasses=sub,
            targets=aim,
            grid=grid,
            degree=degree,
            ridge=ridge,
            waveform=waveform,
        )
    return classifiers
