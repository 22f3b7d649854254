"""Training without Lightning: fit both variants, train their exemplars, ship a model directory.

:func:`fit` is the whole of training in plain torch: the Fisher projections and the initial
exemplars (:func:`~torchreal.training.variants.fit_variants`), then the LVQ epochs, each step
the one the Lightning module takes (:mod:`torchreal.training.schedule`). :func:`train_model`
adds the evaluation, the calibration and the model directory
(:func:`~torchreal.training.report.write_report`, which the Lightning job calls too).

The loop shuffles with a generator of its own seed, where Lightning's sampler draws from the
global torch seed, so the two visit the batches in other orders and end a case apart here and
there, not bit for bit.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor
from torch.utils.data import DataLoader

from torchreal.data import RandomNoise, SimulatedResponses
from torchreal.data.augment import augment_ranges
from torchreal.features import LogPowerDecay
from torchreal.nn import RealizationClassifier
from torchreal.nn.regression import DEFAULT_RIDGE
from torchreal.patterns import Dichotomy, Partition, grid_cells, grid_exemplars
from torchreal.sim import Structure, StructureDescription, default_window
from torchreal.training.report import write_report
from torchreal.training.schedule import (
    LVQ_MODES,
    LVQSchedule,
    batch_generator,
    lvq_step,
    variant_batch,
)
from torchreal.training.variants import (
    DEFAULT_SHRINKAGE,
    DEFAULT_TRAIN_SNRS,
    VARIANTS,
    fit_variants,
    training_noise,
)

__all__ = ["Fitted", "TrainingOptions", "fit", "train_exemplars", "train_model"]


@dataclass(frozen=True)
class TrainingOptions:
    """How the classifier is trained (the Lightning module's ``model.*`` options and epochs).

    Attributes:
        exemplars_per_class: exemplars per class in the Hamming layer.
        num_components: Fisher components m; default classes - 1.
        shrinkage: Fisher shrinkage per variant; default
            :data:`~torchreal.training.variants.DEFAULT_SHRINKAGE`.
        lr: initial LVQ rate, falling linearly to zero over the epochs.
        attract_epochs: early epochs in which correct classifications attract.
        lvq_mode: ``"vectorized"`` or ``"sequential"`` LVQ batches.
        train_snrs: white-noise SNRs of the noise-aware variant's copies; default
            :data:`~torchreal.training.variants.DEFAULT_TRAIN_SNRS`.
        train_levels: proportional noise levels of its copies, with ``train_floor``.
        train_floor: their minimum noise level, in the response's unit.
        copies: noisy copies per training response and noise setting.
        augment: ranges of a measured record's nuisances added to the copies (``gain``,
            ``offset`` as a fraction of the rms, ``shift`` in s, ``frequency``; see
            :class:`~torchreal.data.augment.RecordAugmentation`); None: none. Its
            ``stiffness`` range is the training set's, simulated again
            (:func:`~torchreal.training.protocol.experiment_datasets`' ``augment``).
        recommended: the variant shipped as ``model.pt2``.
        seed: seed of the copies, the exemplars' spread and the shuffling.
        epochs: LVQ epochs.
        batch_size: training samples per LVQ step (before the noisy copies).
        fisher_cells: ``None`` fits the projections on the classes (the paper's way); an
            integer b >= 1 fits them on the grid cells of the partition's cuts, each knot's
            range also cut into b equal parts (:func:`~torchreal.patterns.grid_cells`), with
            ``exemplars_per_class`` exemplars per cell.
        regression: ``None`` (the paper's layers alone), or the degree d of a
            :class:`~torchreal.nn.PatternRegression` between the projection and the Hamming
            layer: the knot values read off the projected features, the exemplars on the grid
            of :func:`~torchreal.patterns.grid_exemplars` (``exemplars_per_class`` unused).
        regression_ridge: its relative ridge.
        waveform_components: r > 0 appends each record's r leading waveform components (the
            clean training responses' principal directions,
            :class:`~torchreal.features.WaveformComponents`) to its log-power features ahead
            of the projection; 0, the paper's features alone.
    """

    exemplars_per_class: int = 4
    num_components: int | None = None
    shrinkage: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_SHRINKAGE))
    lr: float = 0.05
    attract_epochs: int = 2
    lvq_mode: str = "vectorized"
    train_snrs: tuple[float, ...] | None = None
    train_levels: tuple[float, ...] = ()
    train_floor: float = 1e-4
    copies: int = 4
    augment: Mapping[str, Any] | None = None
    recommended: str = "noise_aware"
    seed: int = 0
    epochs: int = 20
    batch_size: int = 64
    fisher_cells: int | None = None
    regression: int | None = None
    regression_ridge: float = DEFAULT_RIDGE
    waveform_components: int = 0

    def __post_init__(self) -> None:
        if self.recommended not in VARIANTS:
            raise ValueError(
                f"recommended must be one of {VARIANTS}, received {self.recommended!r}"
            )
        if self.lvq_mode not in LVQ_MODES:
            raise ValueError(f"lvq_mode must be one of {LVQ_MODES}, received {self.lvq_mode!r}")
        for name in ("exemplars_per_class", "copies", "epochs", "batch_size"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be at least 1, received {getattr(self, name)!r}")
        count = self.waveform_components
        if isinstance(count, bool) or int(count) != count or count < 0:
            raise ValueError(f"waveform_components must be an integer >= 0, received {count!r}")
        cells = self.fisher_cells
        if cells is not None and (isinstance(cells, bool) or int(cells) != cells or cells < 1):
            raise ValueError(f"fisher_cells must be None or an integer >= 1, received {cells!r}")
        degree = self.regression
        if degree is not None and (isinstance(degree, bool) or int(degree) != degree or degree < 1):
            raise ValueError(f"regression must be None or an integer >= 1, received {degree!r}")
        ridge = self.regression_ridge
        if not (isinstance(ridge, int | float) and math.isfinite(ridge) and ridge >= 0):
            raise ValueError(f"regression_ridge must be finite and >= 0, received {ridge!r}")

    def regression_inputs(
        self, partition: Partition | Dichotomy | None, patterns: Any
    ) -> dict[str, Any]:
        """``fit_variants``' regression keywords: the targets, the grid, degree and ridge.

        Empty without ``regression``.

        Args:
            partition: the pattern classes; needed with ``regression``.
            patterns: (N, K) the training patterns.

        Raises:
            ValueError: ``regression`` without a partition.
        """
        if self.regression is None:
            return {}
        partition = _required(partition, f"regression={self.regression}")
        space = partition.space
        width = np.where(space.upper > space.lower, space.upper - space.lower, 1.0)
        targets = (np.asarray(patterns, dtype=np.float64) - space.lower) / width
        points, classes = grid_exemplars(partition)
        return {
            "targets": torch.from_numpy(targets),
            "grid": (torch.from_numpy(points), torch.from_numpy(classes)),
            "degree": int(self.regression),
            "ridge": float(self.regression_ridge),
        }

    def subclasses(self, partition: Partition | Dichotomy | None, patterns: Any) -> Tensor | None:
        """The cells the projections are fit on (``fisher_cells``), or None for the classes.

        Args:
            partition: the pattern classes; needed with ``fisher_cells``.
            patterns: (N, K) the training patterns.

        Raises:
            ValueError: ``fisher_cells`` without a partition.
        """
        if self.fisher_cells is None:
            return None
        partition = _required(partition, f"fisher_cells={self.fisher_cells}")
        cells, _ = grid_cells(partition, patterns, self.fisher_cells)
        return torch.from_numpy(cells)

    def noise(
        self,
        reference_rms: float,
        *,
        window_samples: int | None = None,
        dt: float | None = None,
    ) -> RandomNoise:
        """The noise-aware variant's noise at the training set's overall rms.

        ``window_samples``: the proportional levels' moving-rms window, the features' window
        in samples (needed with ``train_levels``); ``dt``: the responses' sampling interval
        (needed with ``augment``).
        """
        return training_noise(
            reference_rms,
            self.train_snrs,
            self.train_levels,
            self.train_floor,
            window_samples=window_samples,
            augment=self.augment,
            dt=dt,
        )

    def protocol(self) -> dict[str, Any]:
        """What the noise-aware variant was trained on, as ``results.json`` records it."""
        snrs = DEFAULT_TRAIN_SNRS if self.train_snrs is None else self.train_snrs
        return {
            "snrs": ["inf" if math.isinf(s) else s for s in snrs],
            "levels": list(self.train_levels),
            "floor": self.train_floor if self.train_levels else None,
            "augment": augment_ranges(self.augment) if self.augment else None,
        }


def _required(partition: Partition | Dichotomy | None, option: str) -> Partition | Dichotomy:
    """``partition``, or the error that ``option`` needs it."""
    if partition is None:
        raise ValueError(f"{option} needs the partition of the training patterns")
    return partition


@dataclass(frozen=True)
class Fitted:
    """Trained classifiers and the scale they were trained at.

    Attributes:
        classifiers: ``{variant: classifier}``.
        reference_rms: the training set's overall rms (Table 1's SNR scale).
    """

    classifiers: dict[str, RealizationClassifier]
    reference_rms: float


def train_exemplars(
    classifiers: Mapping[str, RealizationClassifier],
    train: SimulatedResponses,
    *,
    noise: RandomNoise,
    options: TrainingOptions,
) -> None:
    """Train every variant's exemplars in place over ``options.epochs`` LVQ epochs.

    Args:
        classifiers: ``{variant: classifier}`` with fitted projections (:func:`fit`).
        train: the training set; its items' noise is drawn afresh each epoch.
        noise: the noise-aware variant's noise (:meth:`TrainingOptions.noise`).
        options: the schedule, the copies, the seed and the batch size.
    """
    schedule = LVQSchedule(
        lr=options.lr,
        attract_epochs=options.attract_epochs,
        epochs=options.epochs,
        mode=options.lvq_mode,
    )
    steps = {variant: schedule.optimizer(classifiers[variant]) for variant in classifiers}
    shuffle = torch.Generator().manual_seed(options.seed)
    for epoch in range(options.epochs):
        train.set_epoch(epoch)
        loader = DataLoader(train, batch_size=options.batch_size, shuffle=True, generator=shuffle)
        for batch, (responses, labels) in enumerate(loader):
            generator = batch_generator(options.seed, epoch, batch)
            for variant, (optimizer, _) in steps.items():
                x, y = variant_batch(
                    variant,
                    responses,
                    labels,
                    noise=noise,
                    copies=options.copies,
                    generator=generator,
                )
                lvq_step(classifiers[variant], optimizer, x, y)
        for optimizer, scheduler in steps.values():
            optimizer.end_epoch()
            scheduler.step()


def fit(
    train: SimulatedResponses,
    num_classes: int,
    *,
    features: LogPowerDecay | None = None,
    options: TrainingOptions | None = None,
    partition: Partition | Dichotomy | None = None,
    lvq: bool = True,
) -> Fitted:
    """Fit both variants on the training set and train their exemplars, without Lightning.

    Args:
        train: the training set (the dichotomy's samples, :mod:`torchreal.training.protocol`).
        num_classes: C.
        features: the feature extractor; default :class:`~torchreal.features.LogPowerDecay`
            of the records' length.
        options: how to train; default :class:`TrainingOptions`.
        partition: the classes of the training patterns; needed with
            ``options.fisher_cells``.
        lvq: train the exemplars over ``options.epochs``; False keeps them as fit (what the
            LVQ epochs change, ``benchmarks/first_stage.py`` measures).

    Returns:
        The trained classifiers, ready for :func:`~torchreal.training.report.write_report`.
    """
    options = options or TrainingOptions()
    clean = train.clean.to(torch.float32)
    reference_rms = float(clean.pow(2).mean().sqrt())
    window = None if features is None else features.window_samples
    dt = None if features is None else features.dt  # augment needs the features' dt
    noise = options.noise(reference_rms, window_samples=window, dt=dt)
    classifiers = fit_variants(
        clean,
        train.labels,
        num_classes,
        noise=noise,
        features=features,
        exemplars_per_class=options.exemplars_per_class,
        num_components=options.num_components,
        shrinkage=options.shrinkage,
        copies=options.copies,
        seed=options.seed,
        subclasses=options.subclasses(partition, train.patterns),
        waveform_components=options.waveform_components,
        **options.regression_inputs(partition, train.patterns),
    )
    if lvq:
        train_exemplars(classifiers, train, noise=noise, options=options)
    return Fitted(classifiers, reference_rms)


def train_model(
    output_dir: str | os.PathLike[str],
    *,
    description: StructureDescription,
    structure: Structure,
    designed: Dichotomy,
    datasets: Mapping[str, SimulatedResponses],
    features: LogPowerDecay | None = None,
    options: TrainingOptions | None = None,
    repeats: int = 10,
    plots: bool = True,
) -> dict[str, Any]:
    """Train, evaluate, calibrate and write a model directory, without Lightning.

    Args:
        output_dir: the model directory to write (with ``results.json`` and the figures).
        description: the structure's description (kept in the directory).
        structure: the structure built from it.
        designed: the pattern classes (:func:`~torchreal.training.protocol.design_classes`).
        datasets: the protocol's datasets
            (:func:`~torchreal.training.protocol.experiment_datasets`).
        features: the feature extractor; default the log-power features of the structure's
            record with its :func:`~torchreal.sim.default_window`.
        options: how to train.
        repeats: noise draws per test case in the tables.
        plots: write the figures.

    Returns:
        The results written to ``results.json``.
    """
    options = options or TrainingOptions()
    start = time.perf_counter()
    if features is None:  # the structure's own window, as the job's default
        features = LogPowerDecay(
            dt=structure.dt, window=default_window(structure), num_samples=structure.num_samples
        )
    fitted = fit(
        datasets["train"],
        designed.num_classes,
        features=features,
        options=options,
        partition=designed.partition,
    )
    return write_report(
        Path(output_dir),
        classifiers=fitted.classifiers,
        recommended=options.recommended,
        reference_rms=fitted.reference_rms,
        datasets=datasets,
        dichotomy=designed,
        structure=structure,
        description=description,
        fit_seconds=time.perf_counter() - start,
        repeats=repeats,
        training_noise=options.protocol(),
        plots=plots,
    )
