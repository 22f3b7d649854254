"""Synthetic problems: damped responses whose class is the decay rate; a fitted classifier."""

import math

import torch

from torchreal.features import LogPowerDecay
from torchreal.nn import fit_classifier
from torchreal.optim import LVQ

WINDOW = 1.36
"""The feature window of the synthetic responses, s: two periods of their 1.47 Hz."""


def damped_responses(batch, num_classes=4, length=5000, dtype=torch.float32, seed=0):
    """(batch, length) decaying 1.47 Hz oscillations; class k decays at rate 0.05 (k + 1) 1/s."""
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(length, dtype=torch.float64) * 0.01
    labels = torch.arange(batch) % num_classes
    rate = (
        0.05
        * (labels[:, None] + 1).double()
        * (1 + 0.05 * torch.randn(batch, 1, generator=g, dtype=torch.float64))
    )
    amplitude = 0.005 * (1 + 0.1 * torch.randn(batch, 1, generator=g, dtype=torch.float64))
    phase = 2 * math.pi * torch.rand(batch, 1, generator=g, dtype=torch.float64)
    a = amplitude * torch.exp(-rate * t) * torch.sin(2 * math.pi * 1.47 * t + phase)
    a = a + 1e-6 * torch.randn(batch, length, generator=g, dtype=torch.float64)
    return a.to(dtype), labels


def small_classifier(
    dtype=torch.float32, exemplars_per_class=2, num_train=200, features=None, length=5000
):
    """A classifier fitted on ``num_train`` synthetic responses (Fisher + a few LVQ epochs)."""
    x, y = damped_responses(num_train, length=length, dtype=dtype)
    classifier = fit_classifier(
        x,
        y,
        exemplars_per_class=exemplars_per_class,
        shrinkage=1e-3,
        features=LogPowerDecay(window=WINDOW) if features is None else features,
        generator=torch.Generator().manual_seed(0),
    )
    with torch.no_grad():
        z = classifier.embed(x)
    similarity = classifier.similarity
    opt = LVQ(
        [similarity.exemplars],
        similarity.exemplar_labels,
        lr=0.05,
        attract_epochs=1,
        mode="vectorized",
    )
    for _ in range(3):
        opt.step(z, y)
        opt.end_epoch()
    return classifier
