"""Pattern designation: the piecewise-linear parameter space of the unknown function."""

from torchreal.patterns.space import PiecewiseLinearSpace, piecewise_linear

__all__ = ["PiecewiseLinearSpace", "piecewise_linear"]
