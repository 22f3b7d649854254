"""Pattern designation: the piecewise-linear parameter space and its top-down dichotomy."""

from torchreal.patterns.dichotomy import dichotomy, log_power_features, variation
from torchreal.patterns.partition import Partition
from torchreal.patterns.region import Region, SplitTree
from torchreal.patterns.space import PiecewiseLinearSpace, piecewise_linear

__all__ = [
    "Partition",
    "PiecewiseLinearSpace",
    "Region",
    "SplitTree",
    "dichotomy",
    "log_power_features",
    "piecewise_linear",
    "variation",
]
