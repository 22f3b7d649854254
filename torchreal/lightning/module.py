"""LightningModule: fit the Fisher projection, then train the exemplars with the LVQ optimiser.

Two variants are trained side by side on the same batches (:mod:`torchreal.training`):
``faithful`` (Fisher projection and exemplars fit on clean responses, as the paper did) and
``noise_aware`` (both fit on noisy copies of the training responses at the noise levels the
classifier will meet). This module is the Lightning glue around those recipes.

Under data parallelism (``--trainer.strategy ddp --trainer.devices W``) each rank embeds its own
batch, the W batches are gathered (``all_gather``, in rank order) and every rank applies the
same LVQ step to the gathered (W B)-sample batch: the step one process takes on that batch, so
the ranks' exemplars stay identical without a broadcast, in either LVQ mode. An epoch then has
1/W of the steps, each on W times the samples (where W does not divide the training set, the
sampler repeats a few samples to fill the last batches). The Fisher projections are fit on the whole
training set on every rank, before training, so they agree too.
"""

from __future__ import annotations

from typing import Any, cast

import lightning as L
import torch
from torch import Tensor

from torchreal._config import choice, integer, number, numbers
from torchreal.data import GaussianNoise, RandomNoise
from torchreal.data.augment import augment_ranges
from torchreal.features import LogPowerDecay, WaveformComponents
from torchreal.nn import (
    FeatureCentring,
    FisherProjection,
    HammingSimilarity,
    MaxNet,
    PatternRegression,
    RealizationClassifier,
)
from torchreal.nn.regression import DEFAULT_RIDGE
from torchreal.training import DEFAULT_SHRINKAGE, VARIANTS, fit_variants
from torchreal.training.fitting import TrainingOptions
from torchreal.training.schedule import (
    LVQ_MODES,
    LVQSchedule,
    batch_generator,
    lvq_step,
    monitor_generator,
    variant_batch,
)

__all__ = ["VARIANTS", "RealizationModule"]

_FEATURE_OPTIONS = ("dt", "window", "left", "right", "num_points", "floor", "num_samples")


class RealizationModule(L.LightningModule):
    """Trains the realization classifier (manual optimisation: LVQ steps, no autograd).

    Args:
        exemplars_per_class: exemplars per class in the Hamming layer.
        num_components: Fisher components m; default classes - 1.
        shrinkage: Fisher shrinkage of the within-class scatter, per variant: the plain form
            (0) is singular on 256 smooth features from a few hundred clean samples.
        lr: initial LVQ rate, decayed linearly to zero over the epochs.
        attract_epochs: early epochs in which correct classifications attract.
        lvq_mode: ``"vectorized"`` or ``"sequential"`` LVQ batches.
        train_snrs: white-noise SNRs of the noise-aware variant's copies (inf for clean); the
            fixed noise std is the training set's overall rms over the SNR, as in Table 1.
        train_levels: proportional noise levels of its copies (Table 2), with ``train_floor``.
        train_floor: their minimum noise level.
        copies: noisy copies per training response and noise setting, for the Fisher fit.
        augment: ranges of a measured record's nuisances added to the noise-aware copies:
            ``{gain: [0.9, 1.1], offset: [-0.05, 0.05], shift: [0, 0.1], frequency: [0.98,
            1.02]}`` (offset a fraction of the rms, shift in s; any subset;
            :class:`~torchreal.data.augment.RecordAugmentation`), and ``stiffness: [0.98,
            1.02]``: the training set simulated again with the springs at those scales (the
            data module does, linked by the job); the model directory's manifest records them.
        recommended: the variant shipped as ``model.pt``.
        seed: seed of the noise copies and the exemplar initialisation.
        fisher_cells: fit the projections on the grid cells of the partition's cuts, each
            knot's range also cut into this many equal parts, with ``exemplars_per_class``
            exemplars per cell (:func:`~torchreal.patterns.grid_cells`); ``None`` (the
            default, the paper's way) fits them on the classes.
        regression: the degree of a :class:`~torchreal.nn.PatternRegression` between the
            projection and the Hamming layer, which reads the knot values off the projected
            features, with the exemplars on :func:`~torchreal.patterns.grid_exemplars`' grid
            (``exemplars_per_class`` unused); ``None`` (the default, the paper's layers alone):
            none.
        regression_ridge: its relative ridge.
        waveform_components: r > 0 appends each record's r leading waveform components (the
            clean training responses' principal directions,
            :class:`~torchreal.features.WaveformComponents`) to its log-power features ahead of
            the projection; 0 (the default, the paper's features): none.
    """

    def __init__(
        self,
        exemplars_per_class: int = 4,
        num_components: int | None = None,
        shrinkage: dict[str, float] | None = None,
        lr: float = 0.05,
        attract_epochs: int = 2,
        lvq_mode: str = "vectorized",
        train_snrs: list[float] | None = None,
        train_levels: list[float] | None = None,
        train_floor: float = 1e-4,
        copies: int = 4,
        recommended: str = "noise_aware",
        seed: int = 0,
        augment: dict[str, Any] | None = None,
        fisher_cells: int | None = None,
        regression: int | None = None,
        regression_ridge: float = DEFAULT_RIDGE,
        waveform_components: int = 0,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        shrinkage = dict(shrinkage or {})
        for variant, value in shrinkage.items():
            choice("model.shrinkage's keys", variant, VARIANTS)
            number(f"model.shrinkage.{variant}", value, positive=False)
            if not 0.0 <= value <= 1.0:
                raise ValueError(
                    f"model.shrinkage.{variant} must lie in [0, 1], received {value!r}"
                )
        self.settings = TrainingOptions(
            exemplars_per_class=integer("model.exemplars_per_class", exemplars_per_class),
            num_components=(
                None if num_components is None else integer("model.num_components", num_components)
            ),
            shrinkage={**DEFAULT_SHRINKAGE, **shrinkage},
            lr=number("model.lr", lr),
            attract_epochs=integer("model.attract_epochs", attract_epochs, minimum=0),
            lvq_mode=choice("model.lvq_mode", lvq_mode, LVQ_MODES),
            train_snrs=(
                None
                if train_snrs is None
                else numbers("model.train_snrs", train_snrs, allow_inf=True)
            ),
            train_levels=(
                ()
                if train_levels is None
                else numbers("model.train_levels", train_levels, empty=True)
            ),
            train_floor=number("model.train_floor", train_floor),
            copies=integer("model.copies", copies),
            augment=_augment("model.augment", augment),
            recommended=choice("model.recommended", recommended, VARIANTS),
            seed=integer("model.seed", seed, minimum=0),
            fisher_cells=(
                None if fisher_cells is None else integer("model.fisher_cells", fisher_cells)
            ),
            regression=None if regression is None else integer("model.regression", regression),
            regression_ridge=number("model.regression_ridge", regression_ridge, positive=False),
            waveform_components=integer(
                "model.waveform_components", waveform_components, minimum=0
            ),
        )
        self.automatic_optimization = False
        self.shrinkage = dict(self.settings.shrinkage)
        self.classifiers = torch.nn.ModuleDict()
        self.reference_rms = 0.0

    # -- building --------------------------------------------------------------------------------

    def classifier(self, variant: str) -> RealizationClassifier:
        """The trained classifier of ``variant`` ("noise_aware" or "faithful")."""
        return cast(RealizationClassifier, self.classifiers[variant])

    def _optimizer_list(self) -> list[Any]:
        optimizers = self.optimizers()
        return list(optimizers) if isinstance(optimizers, list) else [optimizers]

    def training_noise(self, features: LogPowerDecay | None = None) -> RandomNoise:
        """The noise-aware variant's noise: one setting per copy, clean included.

        The proportional levels' window is the features' (``features``, else the fitted
        classifiers').
        """
        if features is None and len(self.classifiers):
            features = self.classifier(VARIANTS[0]).features
        window = None if features is None else int(features.window_samples)
        dt = None if features is None else float(features.dt)
        return self.settings.noise(self.reference_rms, window_samples=window, dt=dt)

    def fit_classifiers(
        self,
        responses: Tensor,
        labels: Tensor,
        num_classes: int,
        features: LogPowerDecay | None = None,
        subclasses: Tensor | None = None,
        regression: dict[str, Any] | None = None,
    ) -> None:
        """Fit both variants' projections and initial exemplars on the training set (N, T).

        ``subclasses``: (N,) the cells the projections are fit on (``fisher_cells``), or None.
        ``regression``: the regression's keywords of :func:`fit_variants`
        (:meth:`TrainingOptions.regression_inputs`), or None.
        """
        h = self.settings
        responses = responses.to(torch.float32)
        self.reference_rms = float(responses.pow(2).mean().sqrt())
        fitted = fit_variants(
            responses,
            labels,
            num_classes,
            noise=self.training_noise(features),
            features=features,
            exemplars_per_class=h.exemplars_per_class,
            num_components=h.num_components,
            shrinkage=self.shrinkage,
            copies=h.copies,
            seed=h.seed,
            subclasses=subclasses,
            waveform_components=h.waveform_components,
            **(regression or {}),
        )
        for variant, classifier in fitted.items():
            self.classifiers[variant] = classifier

    def setup(self, stage: str) -> None:
        """Fit the projections on the datamodule's training set (skipped when restored)."""
        if len(self.classifiers):
            return
        data = getattr(self.trainer, "datamodule", None)
        if data is None:
            raise RuntimeError("RealizationModule needs a ResponseDataModule to fit")
        train = data.datasets["train"]
        self.fit_classifiers(
            train.clean,
            train.labels,
            data.partition.num_classes,
            features=data.features,
            subclasses=self.settings.subclasses(data.partition, train.patterns),
            regression=self.settings.regression_inputs(data.partition, train.patterns),
        )

    # -- training --------------------------------------------------------------------------------

    def schedule(self) -> LVQSchedule:
        """The LVQ schedule over the trainer's epochs (:mod:`torchreal.training.schedule`)."""
        h = self.settings
        epochs = max(int(self.trainer.max_epochs or 1), 1)
        return LVQSchedule(lr=h.lr, attract_epochs=h.attract_epochs, epochs=epochs, mode=h.lvq_mode)

    def configure_optimizers(self) -> Any:
        """One LVQ optimiser per variant, each with a rate falling linearly to zero."""
        schedule = self.schedule()
        pairs = [schedule.optimizer(self.classifier(variant)) for variant in VARIANTS]
        return [optimizer for optimizer, _ in pairs], [scheduler for _, scheduler in pairs]

    def _generator(self, batch_idx: int) -> torch.Generator:
        """The noisy copies' generator of this batch, on this rank (:func:`batch_generator`)."""
        rank = self.global_rank if self._trainer is not None else 0
        return batch_generator(self.settings.seed, self.current_epoch, batch_idx, rank)

    def _monitor_generator(self, batch_idx: int) -> torch.Generator:
        """The noise of the logged SNR-15 accuracy (:func:`monitor_generator`)."""
        return monitor_generator(self.settings.seed, self.current_epoch, batch_idx)

    def _global_batch(self, x: Tensor, y: Tensor) -> tuple[Tensor, Tensor]:
        """Every rank's batch, in rank order (see the module docstring).

        Each rank then takes the same LVQ step, the one a single process takes on the
        (W B)-sample batch.
        """
        if self._trainer is None or self.trainer.world_size == 1:
            return x, y
        gathered = (cast(Tensor, self.all_gather(t)) for t in (x, y))
        return cast(tuple[Tensor, Tensor], tuple(g.flatten(0, 1) for g in gathered))

    def training_step(self, batch: tuple[Tensor, Tensor], batch_idx: int) -> None:
        """One LVQ step per variant on this batch (noisy copies for the noise-aware one)."""
        responses, labels = batch
        generator = self._generator(batch_idx)
        noise = self.training_noise()
        for variant, optimizer in zip(VARIANTS, self._optimizer_list(), strict=True):
            x, y = variant_batch(
                variant,
                responses,
                labels,
                noise=noise,
                copies=self.settings.copies,
                generator=generator,
            )
            wrong, count = lvq_step(
                self.classifier(variant), optimizer.optimizer, x, y, gather=self._global_batch
            )
            self.log(
                f"train_error/{variant}",
                wrong / count,
                on_epoch=True,
                on_step=False,
                batch_size=count,
            )

    def on_train_epoch_start(self) -> None:  # noqa: D102
        datamodule = getattr(self.trainer, "datamodule", None)
        if datamodule is not None and "train" in getattr(datamodule, "datasets", {}):
            datamodule.datasets["train"].set_epoch(self.current_epoch)

    def on_train_end(self) -> None:
        """Under data parallelism, check that every rank holds the same exemplars."""
        if self.trainer.world_size == 1:
            return
        for variant in VARIANTS:
            exemplars = self.classifier(variant).similarity.exemplars.detach()
            gathered = cast(Tensor, self.all_gather(exemplars))
            if not bool((gathered == exemplars).all()):
                raise RuntimeError(
                    f"the ranks' {variant} exemplars differ after training (rank "
                    f"{self.global_rank}); the LVQ steps were not the same on every rank"
                )

    def on_train_epoch_end(self) -> None:  # noqa: D102
        for optimizer in self._optimizer_list():
            optimizer.optimizer.end_epoch()
        schedulers = self.lr_schedulers()
        for scheduler in schedulers if isinstance(schedulers, list) else [schedulers]:
            if scheduler is not None:
                scheduler.step()

    def _accuracy_step(self, batch: tuple[Tensor, Tensor], batch_idx: int, prefix: str) -> None:
        responses, labels = batch
        # Drawn on the generator's device (the CPU): the same noise on any device.
        noise = GaussianNoise(std=self.reference_rms / 15.0)
        noisy = noise(responses, self._monitor_generator(batch_idx))
        for variant in VARIANTS:
            for name, x in (("clean", responses), ("snr15", noisy)):
                correct = (self.classifier(variant)(x) == labels).float().mean()
                self.log(f"{prefix}_accuracy/{variant}/{name}", correct, batch_size=labels.numel())

    def validation_step(self, batch: tuple[Tensor, Tensor], batch_idx: int) -> None:  # noqa: D102
        self._accuracy_step(batch, batch_idx, "val")

    def test_step(self, batch: tuple[Tensor, Tensor], batch_idx: int) -> None:  # noqa: D102
        self._accuracy_step(batch, batch_idx, "test")

    # -- checkpoints -------------------------------------------------------------------------------

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Keep what rebuilding the classifiers needs: shapes, the rms, the partition."""
        checkpoint["reference_rms"] = self.reference_rms
        checkpoint["num_classes"] = {
            v: int(self.classifier(v).num_classes) for v in self.classifiers
        }
        checkpoint["features"] = {
            v: {k: getattr(self.classifier(v).features, k) for k in _FEATURE_OPTIONS}
            for v in self.classifiers
        }
        datamodule = getattr(self.trainer, "datamodule", None) if self._trainer else None
        partition = getattr(datamodule, "partition", None)
        if partition is not None:
            checkpoint["partition"] = partition.to_dict()

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Rebuild empty classifiers of the saved shapes so the state dict can fill them."""
        self.reference_rms = float(checkpoint.get("reference_rms", 0.0))
        state = checkpoint["state_dict"]
        for variant in VARIANTS:
            prefix = f"classifiers.{variant}."
            weight = state.get(prefix + "projection.weight")
            if weight is None:
                continue
            projection = FisherProjection(
                in_features=weight.shape[1], num_components=weight.shape[0]
            )
            exemplars = state[prefix + "similarity.exemplars"]
            labels = state[prefix + "similarity.exemplar_labels"]
            similarity = HammingSimilarity(
                torch.zeros_like(exemplars),
                labels.clone(),
                num_classes=checkpoint["num_classes"][variant],
            )
            features = LogPowerDecay(**checkpoint.get("features", {}).get(variant, {}))
            regression, centring = None, None
            terms = state.get(prefix + "regression.terms")
            if terms is not None:
                regression = PatternRegression(
                    in_features=weight.shape[0],
                    out_features=exemplars.shape[1],
                    degree=terms.shape[1],
                )
                centring = FeatureCentring(torch.zeros(weight.shape[1]))
            waveform = None
            basis = state.get(prefix + "waveform.basis")
            if basis is not None:
                waveform = WaveformComponents(
                    torch.zeros(basis.shape[1]), torch.zeros_like(basis), 1.0
                )
            self.classifiers[variant] = RealizationClassifier(
                features, projection, similarity, MaxNet(), regression, centring, waveform
            )


def _augment(name: str, options: Any) -> dict[str, Any] | None:
    """The ``augment`` ranges, checked now: a bad range fails before anything is simulated."""
    if not options:
        return None
    try:
        augment_ranges(options)
    except ValueError as error:
        raise ValueError(str(error).replace("augment", name, 1)) from None
    return dict(options)
