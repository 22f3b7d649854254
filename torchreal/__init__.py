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
from torchreal.features import LogPowerDecay, log_power_decay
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
from torchreal.patterns import Partition, PiecewiseLinearSpace, dichotomy
from torchreal.sim import SpaceStation, Structure

__version__ = "0.1.0"

__all__ = [
    "LVQ",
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
    "__version__",
    "dichotomy",
    "fisher_directions",
    "hamming_similarity",
    "init_exemplars",
    "log_power_decay",
    "maxnet",
]
