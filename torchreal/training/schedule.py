r"""The LVQ schedule: the rate, the attracting epochs, each batch's noise stream, one step.

Every training loop takes the same steps from here, the Lightning module's
(:class:`~torchreal.lightning.RealizationModule`) and the plain one of
:func:`~torchreal.training.fitting.train_exemplars`:

- one :class:`~torchreal.optim.LVQ` optimiser per variant, its rate falling linearly from
  ``lr`` to zero over the epochs, :math:`\eta_e = \eta (1 - e / E)`, correct answers
  attracting during the first ``attract_epochs`` epochs (the paper's modified LVQ);
- the noise-aware variant's batch is ``copies`` noisy copies of the clean batch per noise
  setting, drawn from the batch's own stream (:func:`batch_generator`);
- the step embeds the batch (features, then the frozen Fisher projection) and moves the
  exemplars, with no gradient.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from torchreal.data.noise import RandomNoise, seeded_generator
from torchreal.nn import RealizationClassifier
from torchreal.optim import LVQ
from torchreal.training.variants import noisy_copies

__all__ = ["LVQSchedule", "batch_generator", "lvq_step", "monitor_generator", "variant_batch"]

LVQ_MODES = ("vectorized", "sequential")

Gather = Callable[[Tensor, Tensor], tuple[Tensor, Tensor]]
"""Every rank's embedded batch and labels, in rank order (data parallelism); identity otherwise."""


@dataclass(frozen=True)
class LVQSchedule:
    r"""How the exemplars are trained: the rate, its decay, the attracting epochs, the mode.

    Attributes:
        lr: the initial rate :math:`\eta`.
        attract_epochs: early epochs in which correct classifications attract.
        epochs: E, the epochs the rate falls to zero over.
        mode: ``"vectorized"`` or ``"sequential"`` batches (:class:`~torchreal.optim.LVQ`).
    """

    lr: float = 0.05
    attract_epochs: int = 2
    epochs: int = 20
    mode: str = "vectorized"

    def optimizer(
        self, classifier: RealizationClassifier
    ) -> tuple[LVQ, torch.optim.lr_scheduler.LambdaLR]:
        """The LVQ optimiser of ``classifier``'s exemplars and its linear rate schedule."""
        similarity = classifier.similarity
        optimizer = LVQ(
            [similarity.exemplars],
            similarity.exemplar_labels,
            lr=self.lr,
            attract_epochs=self.attract_epochs,
            mode=self.mode,
        )
        epochs = max(int(self.epochs), 1)
        scheduler = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda epoch: max(1.0 - epoch / epochs, 0.0)
        )
        return optimizer, scheduler


def batch_generator(seed: int, epoch: int, batch: int, rank: int = 0) -> torch.Generator:
    """The noisy copies' stream of one batch of one epoch, on one rank.

    Rank 0 (and a single process) keeps the torch seeds the shipped models were trained with,
    ``(seed * 1000003 + epoch) * 1000003 + batch``; every other rank draws from the
    :class:`numpy.random.SeedSequence` of ``(seed, epoch, batch, rank)``, so the ranks' copies
    are independent.
    """
    if rank == 0:
        return torch.Generator().manual_seed((seed * 1_000_003 + epoch) * 1_000_003 + batch)
    return seeded_generator(np.random.SeedSequence([seed, epoch, batch, rank]))


def monitor_generator(seed: int, epoch: int, batch: int) -> torch.Generator:
    """The noise of the logged SNR-15 accuracy: a stream of its own, no training batch's.

    The :class:`numpy.random.SeedSequence` of ``(seed, epoch, batch)`` spawned apart
    (``spawn_key=(1,)``); the evaluation's test noise comes from streams of its own root.
    """
    sequence = np.random.SeedSequence([seed, epoch, batch], spawn_key=(1,))
    return seeded_generator(sequence)


def variant_batch(
    variant: str,
    responses: Tensor,
    labels: Tensor,
    *,
    noise: RandomNoise,
    copies: int,
    generator: torch.Generator,
) -> tuple[Tensor, Tensor]:
    """The batch ``variant`` trains on: the clean (B, T) batch, or its noisy copies.

    Returns:
        ``(x, y)``: (B', T) responses on ``responses``' device and (B',) labels, B' = B for
        ``faithful`` and B * copies * settings for ``noise_aware``.
    """
    if variant != "noise_aware":
        return responses, labels
    # The noise is drawn on the generator's device: the same copies on any device.
    return noisy_copies(responses, labels, noise, copies, generator)


def lvq_step(
    classifier: RealizationClassifier,
    optimizer: LVQ,
    responses: Tensor,
    labels: Tensor,
    *,
    gather: Gather | None = None,
) -> tuple[int, int]:
    """One LVQ step on a batch: embed it (no gradient), gather it, move the exemplars.

    Args:
        classifier: the classifier whose exemplars ``optimizer`` trains.
        optimizer: its LVQ optimiser.
        responses: (B, T) responses.
        labels: (B,) int64 classes.
        gather: under data parallelism, every rank's embedded batch in rank order.

    Returns:
        ``(wrong, count)``: the samples the exemplars misclassified before the step, of all.
    """
    with torch.no_grad():
        embedded, targets = classifier.embed(responses), labels
        if gather is not None:
            embedded, targets = gather(embedded, targets)
    wrong = optimizer.step(features=embedded, targets=targets)
    return int(wrong), int(targets.numel())
