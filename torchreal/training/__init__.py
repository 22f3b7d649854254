"""Training recipes: how the job fits its classifiers, above the layers it composes.

The noise-aware fit (noisy copies of the training responses at the levels the classifier will
meet) and the paper's faithful one, their defaults, and the calibration of a fitted classifier
for :mod:`torchreal.inference.realization`. Lightning glue calls these; so can any training loop.
"""

from torchreal.training.calibration import calibrate
from torchreal.training.variants import (
    DEFAULT_SHRINKAGE,
    DEFAULT_TRAIN_SNRS,
    VARIANTS,
    fit_variants,
    noisy_copies,
    training_noise,
)

__all__ = [
    "DEFAULT_SHRINKAGE",
    "DEFAULT_TRAIN_SNRS",
    "VARIANTS",
    "calibrate",
    "fit_variants",
    "noisy_copies",
    "training_noise",
]
