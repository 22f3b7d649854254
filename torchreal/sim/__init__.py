"""MuJoCo structures with an unknown nonlinear joint element, and their batched free responses.

NumPy and MuJoCo only: nothing here imports torch.
"""

from torchreal.sim.modes import ModalAnalysis, modal_analysis
from torchreal.sim.station import MJCF_PATH, SpaceStation
from torchreal.sim.structure import SimulationError, Structure

__all__ = [
    "MJCF_PATH",
    "ModalAnalysis",
    "SimulationError",
    "SpaceStation",
    "Structure",
    "modal_analysis",
]
