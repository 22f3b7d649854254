"""Refinement: from a record's class to its damping curve, with the simulator in the loop."""

from torchreal.refine.fit import Refinement, refine
from torchreal.refine.posterior import TruncatedGaussian, laplace_covariance
from torchreal.refine.rounds import RoundsRefinement, refine_rounds

__all__ = [
    "Refinement",
    "RoundsRefinement",
    "TruncatedGaussian",
    "laplace_covariance",
    "refine",
    "refine_rounds",
]
