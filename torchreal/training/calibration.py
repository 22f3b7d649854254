"""What :func:`torchreal.realize` needs beside a classifier, and the directory that holds both.

:func:`calibrate` measures the reject distance, the temperature and the amplitude range on
labelled responses; :func:`ship_classifier` calibrates a fitted classifier and writes its model
directory: the one way a model directory is made (the training job, the plain loop of
:mod:`torchreal.training.fitting`, the tests and the notebooks all call it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from torchreal.evaluation.misfit import MISFIT_FALSE_ALARM, misfit_threshold
from torchreal.model import Calibration, save_model
from torchreal.nn import RealizationClassifier
from torchreal.patterns import Partition
from torchreal.sim import Structure, StructureDescription

__all__ = ["calibrate", "ship_classifier"]


def calibrate(
    classifier: RealizationClassifier,
    responses: torch.Tensor,
    labels: torch.Tensor,
    *,
    clean: torch.Tensor | None = None,
    false_alarm: float = MISFIT_FALSE_ALARM,
) -> dict[str, float]:
    """Reject threshold, posterior temperature and amplitude range from labelled responses.

    ``reject_distance``: 1.5 x the 99.9th percentile of the distance from a response's projected
    features to the nearest exemplar. ``temperature``: the mean squared distance per projected
    dimension to the nearest exemplar of the response's own class (the within-class variance
    that makes ``softmax(scores / temperature)`` a Gaussian posterior; see torchreal.realize).
    ``rms_range``: the smallest and largest rms of the responses, so that a record whose scale
    is far outside it (another unit, another sensor) is refused rather than classified.
    ``misfit_threshold`` (with ``clean``): refine's misfit threshold for a ``false_alarm``
    rate, set on noisy copies of the clean responses (256 at most, spread over them)
    (:func:`~torchreal.evaluation.misfit.misfit_threshold`, the features' window for the
    proportional copies).

    Args:
        classifier: the fitted classifier.
        responses: (N, T) labelled responses (clean and noisy copies).
        labels: (N,) their classes.
        clean: (M, T) clean responses of the structure for the misfit threshold; None: none.
        false_alarm: the misfit test's false-alarm rate on records the model explains.

    Returns:
        ``{"reject_distance": r, "temperature": t, "rms_min": a, "rms_max": b}``, with
        ``misfit_threshold`` and ``misfit_false_alarm`` when ``clean`` is given.
    """
    with torch.no_grad():
        embedded = classifier.embed(responses).double()
        exemplars = classifier.similarity.exemplars.double()
        squared = torch.cdist(embedded, exemplars) ** 2
        own = classifier.similarity.exemplar_labels[None, :] == labels[:, None]
        nearest_own = squared.masked_fill(~own, torch.inf).min(dim=-1).values
        rms = responses.double().pow(2).mean(dim=-1).sqrt()
        misfit: dict[str, float] = {}
        if clean is not None:
            window = int(classifier.features.window_samples)
            # At most 256 responses, spread over the set: 2048 noisy copies.
            spread = clean[:: max(1, -(-clean.shape[0] // 256))]
            misfit = {
                "misfit_threshold": misfit_threshold(
                    spread.double().cpu().numpy(), window_samples=window, false_alarm=false_alarm
                ),
                "misfit_false_alarm": float(false_alarm),
            }
        return {
            "reject_distance": 1.5
            * float(torch.quantile(squared.min(dim=-1).values.sqrt(), 0.999)),
            "temperature": float(nearest_own.mean()) / embedded.shape[-1],
            "rms_min": float(rms.min()),
            "rms_max": float(rms.max()),
            **misfit,
        }


def ship_classifier(
    directory: str | os.PathLike[str],
    classifier: RealizationClassifier,
    *,
    partition: Partition,
    structure: Structure,
    description: StructureDescription,
    responses: torch.Tensor,
    labels: torch.Tensor,
    clean: torch.Tensor | None = None,
    probe: torch.Tensor | None = None,
    others: Mapping[str, RealizationClassifier] | None = None,
    info: Mapping[str, Any] | None = None,
    emulator: Mapping[str, np.ndarray] | None = None,
) -> Path:
    """Calibrate ``classifier`` on labelled responses and write its model directory.

    Args:
        directory: where to write (:func:`~torchreal.model.save_model`).
        classifier: the fitted classifier.
        partition: the pattern classes it classifies into.
        structure: the structure it was trained on (its ``dt``, record length, fingerprint and
            axis labels go into the directory).
        description: that structure's description (kept, so it can be rebuilt).
        responses: (N, T) labelled responses to calibrate on (clean and noisy copies).
        labels: (N,) their classes.
        clean: (M, T) clean responses of the structure, on which refine's misfit threshold is
            set (:func:`calibrate`); None: not recorded, refine then sets it on the class
            centres.
        probe: (M, T) responses on which the written programs must agree with ``classifier``;
            default ``responses``.
        others: other variants, written as ``model_<name>.pt``.
        info: extra manifest fields.
        emulator: the arrays of
            :meth:`~torchreal.evaluation.emulated.EmulatedLikelihood.compress`, written as
            ``emulator.npz``; None: none.

    Returns:
        Path: ``directory``.
    """
    calibration = Calibration(
        dt=structure.dt,
        num_samples=structure.num_samples,
        num_classes=partition.num_classes,
        **calibrate(classifier, responses, labels, clean=clean),
    )
    # One curve's labels as a mapping, as before an unknown could hold several; a list else.
    axes: list[dict[str, Any]] = [
        dict(zip(("x", "x_scale", "y"), structure.axis_labels(c), strict=True))
        for c in range(len(structure.curves))
    ]
    return save_model(
        directory,
        classifier,
        partition=partition,
        calibration=calibration,
        structure=description,
        fingerprint=structure.fingerprint,
        others=dict(others or {}),
        probe=responses if probe is None else probe,
        info={"labels": axes[0] if len(axes) == 1 else axes, **(info or {})},
        emulator=emulator,
    )
