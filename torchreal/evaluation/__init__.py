"""Evaluation: the paper's test sets under its two noise models, the Bayes estimate, the figures.

:mod:`~torchreal.evaluation.tables` scores classifiers on test sets (Tables 1 and 2),
:mod:`~torchreal.evaluation.bayes` estimates the best accuracy any classifier could reach on the
same records (:mod:`~torchreal.evaluation.emulated` makes that decision from the training
simulations alone), :mod:`~torchreal.evaluation.figures` draws the job's figures,
:mod:`~torchreal.evaluation.hilbert` is the model-free Hilbert baseline of damping against
amplitude, :mod:`~torchreal.evaluation.equivalent` gives a curve's equivalent damping ratio
(and a stiffness curve's frequency), and :mod:`~torchreal.evaluation.misfit` is refine's
calibrated misfit test.
"""

from torchreal.evaluation.bayes import (
    BayesCheck,
    linearized_bayes_accuracy,
    linearized_bayes_correct,
    sampled_bayes_check,
)
from torchreal.evaluation.emulated import EmulatedLikelihood
from torchreal.evaluation.equivalent import (
    equivalent_damping_ratio,
    equivalent_frequency,
    equivalent_stiffness,
    equivalent_viscous_damping,
    mode_with_spring,
)
from torchreal.evaluation.figures import write_figures
from torchreal.evaluation.hilbert import HilbertDamping, hilbert_damping
from torchreal.evaluation.misfit import (
    MISFIT_FALSE_ALARM,
    MISFIT_SNRS,
    misfit_ratio,
    misfit_threshold,
    noise_weights,
    spectral_noise_std,
)
from torchreal.evaluation.tables import (
    FIXED_SNRS,
    PAPER_STDS,
    PAPER_TABLE1,
    PAPER_TABLE2,
    PROPORTIONAL_FLOORS,
    PROPORTIONAL_LEVELS,
    STATION_REFERENCE_RMS,
    TEST_SETS,
    accuracy,
    bayes_estimate,
    evaluate,
    format_tables,
    noise_tables,
    paper_tables,
    print_tables,
    proportional_floors,
)

__all__ = [
    "FIXED_SNRS",
    "MISFIT_FALSE_ALARM",
    "MISFIT_SNRS",
    "PAPER_STDS",
    "PAPER_TABLE1",
    "PAPER_TABLE2",
    "PROPORTIONAL_FLOORS",
    "PROPORTIONAL_LEVELS",
    "STATION_REFERENCE_RMS",
    "TEST_SETS",
    "BayesCheck",
    "EmulatedLikelihood",
    "HilbertDamping",
    "accuracy",
    "bayes_estimate",
    "equivalent_damping_ratio",
    "equivalent_frequency",
    "equivalent_stiffness",
    "equivalent_viscous_damping",
    "evaluate",
    "format_tables",
    "hilbert_damping",
    "linearized_bayes_accuracy",
    "linearized_bayes_correct",
    "misfit_ratio",
    "misfit_threshold",
    "noise_weights",
    "mode_with_spring",
    "noise_tables",
    "paper_tables",
    "print_tables",
    "proportional_floors",
    "sampled_bayes_check",
    "spectral_noise_std",
    "write_figures",
]
