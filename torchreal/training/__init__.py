"""Training: the recipes, the LVQ schedule, the experiment protocol, and a model directory.

- :mod:`~torchreal.training.variants`: the two variants (the paper's ``faithful`` fit on clean
  responses, the ``noise_aware`` fit on noisy copies) and their defaults;
- :mod:`~torchreal.training.schedule`: the LVQ rate, the attracting epochs, each batch's noise
  stream and one step, the same in every training loop;
- :mod:`~torchreal.training.protocol`: the pattern classes and the seeded train and test sets;
- :mod:`~torchreal.training.calibration`: what :func:`torchreal.realize` needs beside the
  classifier (the reject distance, the temperature, the scale);
- :mod:`~torchreal.training.report`: evaluate, calibrate and write the model directory with
  ``results.json`` and the figures;
- :mod:`~torchreal.training.fitting`: all of it in plain torch, without Lightning (the training job,
  :func:`torchreal.train`, runs the same steps in a Lightning loop).
"""

from torchreal.training.calibration import calibrate, ship_classifier
from torchreal.training.fitting import Fitted, TrainingOptions, fit, train_exemplars, train_model
from torchreal.training.protocol import DATASETS, design_classes, experiment_datasets, fine_grid
from torchreal.training.report import write_report
from torchreal.training.schedule import LVQSchedule, batch_generator, lvq_step, variant_batch
from torchreal.training.variants import (
    DEFAULT_SHRINKAGE,
    DEFAULT_TRAIN_SNRS,
    VARIANTS,
    fit_variants,
    noisy_copies,
    training_noise,
)

__all__ = [
    "DATASETS",
    "DEFAULT_SHRINKAGE",
    "DEFAULT_TRAIN_SNRS",
    "VARIANTS",
    "Fitted",
    "LVQSchedule",
    "TrainingOptions",
    "batch_generator",
    "calibrate",
    "design_classes",
    "experiment_datasets",
    "fine_grid",
    "fit",
    "fit_variants",
    "lvq_step",
    "noisy_copies",
    "ship_classifier",
    "train_exemplars",
    "train_model",
    "training_noise",
    "variant_batch",
    "write_report",
]
