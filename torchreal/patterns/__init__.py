"""Pattern designation: the piecewise-linear parameter space and its top-down dichotomy."""

from torchreal.patterns.cells import cell_edges, grid_cells, grid_exemplars, voronoi_centres
from torchreal.patterns.design import Dichotomy, scatter_matrices
from torchreal.patterns.dichotomy import dichotomy, variation
from torchreal.patterns.partition import Partition
from torchreal.patterns.region import Region, SplitTree
from torchreal.sim._space import PiecewiseLinearSpace, piecewise_linear

__all__ = [
    "Dichotomy",
    "Partition",
    "PiecewiseLinearSpace",
    "Region",
    "SplitTree",
    "cell_edges",
    "dichotomy",
    "grid_cells",
    "grid_exemplars",
    "piecewise_linear",
    "scatter_matrices",
    "variation",
    "voronoi_centres",
]
