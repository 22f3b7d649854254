"""A small model directory, written the way the training job writes one: the benchmarks' and tests'.

A dichotomy of at most ``regions`` classes of ``samples`` patterns each, a one-exemplar
classifier fit on the clean responses with the structure's own feature window, calibrated and
saved by :func:`torchreal.training.ship_classifier` (its misfit threshold set on the same
responses). Seconds to build, where the training job takes minutes.
"""

from __future__ import annotations

import functools
from pathlib import Path

import torch

from torchreal.evaluation.emulated import EmulatedLikelihood
from torchreal.features import LogPowerDecay, log_power_features
from torchreal.nn import RealizationClassifier, fit_classifier
from torchreal.patterns import Dichotomy, dichotomy
from torchreal.sim import Structure, StructureDescription, default_window
from torchreal.training import ship_classifier

__all__ = ["write_small_model"]


def write_small_model(
    directory: Path,
    description: StructureDescription,
    *,
    regions: int = 4,
    samples: int = 16,
    nthread: int = 1,
) -> tuple[Dichotomy, RealizationClassifier, Structure]:
    """Design the classes, fit the classifier, write the model directory.

    Returns:
        The dichotomy, the classifier and the structure built from ``description``.
    """
    structure = description.build(nthread=nthread)
    window = default_window(structure)  # the structure's, as the training job takes it
    designed = dichotomy(
        structure.parameter_space,
        structure.simulate,
        features=functools.partial(log_power_features, dt=structure.dt, window=window),
        samples_per_region=samples,
        max_regions=regions,
        seed=0,
    )
    x = torch.from_numpy(designed.responses).float()
    labels = torch.from_numpy(designed.labels)
    classifier = fit_classifier(
        x,
        labels,
        exemplars_per_class=1,
        shrinkage=1e-2,
        noise=0.0,
        features=LogPowerDecay(dt=structure.dt, window=window),
    )
    ship_classifier(
        directory,
        classifier,
        partition=designed.partition,
        structure=structure,
        description=description,
        responses=x,
        labels=labels,
        clean=x,
        emulator=EmulatedLikelihood.compress(
            designed.partition, designed.samples, designed.responses
        ),
    )
    return designed, classifier, structure
