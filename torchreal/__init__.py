"""torchreal: realization of nonlinear structural parameters by pattern classification.

The method of Gluck, Dai and Karplus: designate pattern classes over a piecewise-linear
parameter space, simulate the structure, extract log-power decay features, and classify a
measured response with a Fisher projection, a Hamming-net similarity layer and a maxnet.
"""

from torchreal.data import (
    GaussianNoise,
    ProportionalNoise,
    RandomPatterns,
    SimulatedResponses,
    SmoothCurves,
)
from torchreal.features import LogPowerDecay, log_power_decay, log_power_features
from torchreal.nn import (
    FisherProjection,
    HammingSimilarity,
    MaxNet,
    RealizationClassifier,
    fisher_directions,
    hamming_similarity,
    init_exemplars,
    maxnet,
)
from torchreal.optim import LVQ
from torchreal.patterns import Dichotomy, Partition, PiecewiseLinearSpace, dichotomy
from torchreal.sim import SpaceStation, Structure, StructureDescription

__version__ = "0.2.0"

__all__ = [
    "LVQ",
    "Dichotomy",
    "FisherProjection",
    "GaussianNoise",
    "HammingSimilarity",
    "LogPowerDecay",
    "MaxNet",
    "Partition",
    "PiecewiseLinearSpace",
    "ProportionalNoise",
    "RandomPatterns",
    "RealizationClassifier",
    "SimulatedResponses",
    "SmoothCurves",
    "SpaceStation",
    "Structure",
    "StructureDescription",
    "__version__",
    "dichotomy",
    "fisher_directions",
    "hamming_similarity",
    "init_exemplars",
    "log_power_decay",
    "log_power_features",
    "maxnet",
]
