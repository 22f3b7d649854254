"""torchreal: realization of nonlinear structural parameters by pattern classification.

The method of Gluck, Dai and Karplus: designate pattern classes over a piecewise-linear
parameter space, simulate the structure, extract log-power decay features, and classify a
measured response with a Fisher projection, a Hamming-net similarity layer and a maxnet.

The top level holds the verbs a user calls and the objects they return::

    import torchreal

    model = torchreal.load_model("outputs/paper")
    realization = torchreal.realize("record.csv", model)
    refinement = torchreal.refine("record.csv", model)
    results = torchreal.train("quick", output_dir="outputs/quick")  # as ``torchreal train``

The building blocks live in their layers, one import path each: :mod:`torchreal.sim`,
:mod:`torchreal.patterns`, :mod:`torchreal.data`, :mod:`torchreal.features`,
:mod:`torchreal.nn`, :mod:`torchreal.optim`, :mod:`torchreal.model`,
:mod:`torchreal.evaluation`, :mod:`torchreal.training`, :mod:`torchreal.inference`,
:mod:`torchreal.lightning`. Nothing is imported until it is used: ``import torchreal`` loads
neither torch nor MuJoCo, so the command line's ``--help`` and the NumPy-only layers stay light.
"""

from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING, Any

from torchreal._version import __version__

if TYPE_CHECKING:
    from torchreal.inference import Realization, Refinement, realize, refine
    from torchreal.lightning import train
    from torchreal.model import TrainedModel, load_model, save_model
    from torchreal.patterns import dichotomy
    from torchreal.sim import SpaceStation, Structure, StructureDescription

# The curated API: name -> the module that defines it.
_API = {
    "Realization": "torchreal.inference",
    "Refinement": "torchreal.inference",
    "SpaceStation": "torchreal.sim",
    "Structure": "torchreal.sim",
    "StructureDescription": "torchreal.sim",
    "TrainedModel": "torchreal.model",
    "dichotomy": "torchreal.patterns",
    "load_model": "torchreal.model",
    "realize": "torchreal.inference",
    "refine": "torchreal.inference",
    "save_model": "torchreal.model",
    "train": "torchreal.lightning",
}

# The building blocks torchreal 0.2 exported here; they still resolve, with a warning, until 0.4.
_MOVED = {
    "LVQ": "torchreal.optim",
    "Dichotomy": "torchreal.patterns",
    "FisherProjection": "torchreal.nn",
    "GaussianNoise": "torchreal.data",
    "HammingSimilarity": "torchreal.nn",
    "LogPowerDecay": "torchreal.features",
    "MaxNet": "torchreal.nn",
    "Partition": "torchreal.patterns",
    "PiecewiseLinearSpace": "torchreal.patterns",
    "ProportionalNoise": "torchreal.data",
    "RandomPatterns": "torchreal.data",
    "RealizationClassifier": "torchreal.nn",
    "SimulatedResponses": "torchreal.data",
    "SmoothCurves": "torchreal.data",
    "fisher_directions": "torchreal.nn",
    "hamming_similarity": "torchreal.nn",
    "init_exemplars": "torchreal.nn",
    "log_power_decay": "torchreal.features",
    "log_power_features": "torchreal.features",
    "maxnet": "torchreal.nn",
}

__all__ = [
    "Realization",
    "Refinement",
    "SpaceStation",
    "Structure",
    "StructureDescription",
    "TrainedModel",
    "__version__",
    "dichotomy",
    "load_model",
    "realize",
    "refine",
    "save_model",
    "train",
]


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    if name in _MOVED:
        warnings.warn(
            f"torchreal.{name} is deprecated and goes in torchreal 0.4: import it from "
            f"{_MOVED[name]}",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module 'torchreal' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
