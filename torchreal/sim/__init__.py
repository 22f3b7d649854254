"""MuJoCo structures with an unknown nonlinear joint element, and their batched free responses.

NumPy and MuJoCo only: nothing here imports torch.
"""

from torchreal.sim.curves import UnknownCurve
from torchreal.sim.dask import close_client, connect_scheduler
from torchreal.sim.description import StructureDescription
from torchreal.sim.dominant import default_window, dominant_frequency
from torchreal.sim.knots import quantile_knots, segment_times
from torchreal.sim.models import APPENDAGE_MJCF, STATION_MJCF
from torchreal.sim.modes import ModalAnalysis, modal_analysis
from torchreal.sim.station import MJCF_PATH, SpaceStation
from torchreal.sim.structure import SimulationError, Structure

__all__ = [
    "APPENDAGE_MJCF",
    "MJCF_PATH",
    "STATION_MJCF",
    "ModalAnalysis",
    "SimulationError",
    "SpaceStation",
    "Structure",
    "StructureDescription",
    "UnknownCurve",
    "close_client",
    "connect_scheduler",
    "default_window",
    "dominant_frequency",
    "modal_analysis",
    "quantile_knots",
    "segment_times",
]
