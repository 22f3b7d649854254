"""Inference: read a measured record, realize its class, refine its curve, many records at once.

:mod:`~torchreal.inference.records` reads and resamples records,
:mod:`~torchreal.inference.measured` makes a measured one the model's input (release, window,
offset and drift, sensors),
:mod:`~torchreal.inference.realization` classifies one with a model directory,
:mod:`~torchreal.inference.refinement` fits the curve with the simulator in the loop
(:mod:`~torchreal.inference.posterior` its band, :mod:`~torchreal.inference.rounds` the paper's
iterative refinement, :mod:`~torchreal.inference.amplitude` the dominant mode's damping ratio
and frequency against amplitude), and :mod:`~torchreal.inference.many` realizes many records in
parallel.
"""

from torchreal.inference.amplitude import EquivalentMode, equivalent_mode
from torchreal.inference.many import RECORD_SUFFIXES, find_records, realize_records
from torchreal.inference.measured import (
    MeasuredRecord,
    find_release,
    load_record,
    prepare_record,
)
from torchreal.inference.posterior import TruncatedGaussian, laplace_covariance
from torchreal.inference.realization import (
    Realization,
    emulated_likelihood,
    plot_realization,
    realize,
)
from torchreal.inference.records import (
    load_response,
    read_record,
    resample_response,
    sampling_interval,
)
from torchreal.inference.refinement import Refinement, refine
from torchreal.inference.rounds import RoundsRefinement, refine_rounds

__all__ = [
    "RECORD_SUFFIXES",
    "EquivalentMode",
    "MeasuredRecord",
    "Realization",
    "Refinement",
    "RoundsRefinement",
    "TruncatedGaussian",
    "find_records",
    "find_release",
    "emulated_likelihood",
    "equivalent_mode",
    "laplace_covariance",
    "load_record",
    "load_response",
    "plot_realization",
    "prepare_record",
    "read_record",
    "realize",
    "realize_records",
    "refine",
    "refine_rounds",
    "resample_response",
    "sampling_interval",
]
