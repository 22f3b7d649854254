"""torchreal: realization of nonlinear structural parameters by pattern classification.

The method of Gluck, Dai and Karplus: designate pattern classes over a piecewise-linear
parameter space, simulate the structure, extract log-power decay features, and classify a
measured response with a Fisher projection, a Hamming-net similarity layer and a maxnet.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
