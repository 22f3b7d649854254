"""The MJCF models kept as package data, loaded by path."""

from importlib import resources
from typing import Any

__all__ = ["APPENDAGE_MJCF", "BUILTIN_STRUCTURES", "STATION_MJCF"]

_ASSETS = resources.files("torchreal.sim") / "assets"

STATION_MJCF = _ASSETS / "space_station.xml"
"""The paper's Space Station Freedom (:class:`~torchreal.sim.SpaceStation`)."""

APPENDAGE_MJCF = _ASSETS / "appendage.xml"
"""A 4-DOF deployable boom with a solar panel at its tip and a nonlinear damper at its root
hinge ``root``, released from a deflection (keyframe ``released``); the tip's angular
accelerometer is ``tip_angacc``. ``torchreal train --config appendage`` trains on it."""

BUILTIN_STRUCTURES: dict[str, dict[str, Any]] = {
    "appendage": {
        "mjcf": APPENDAGE_MJCF,
        "joints": ["root"],
        "sensors": ["tip_angacc"],
        "knots": [0.11, 0.22, 0.33, 0.44],  # root rates, rad/s; the decay peaks at 0.41
        "lower": 0.2,  # f(w) >= 0.2 |w| N m (w in rad/s)
        "upper": 3.0,  # f(w) <= 3.0 |w| N m
        "keyframe": "released",
        "duration": 20.0,  # s
        "dt": 0.01,  # s
        "unknown": "damping",
    },
}
"""The MJCF structures named in a config (``data.structure: {appendage: {}}``), with the
options of their experiment; keys given under the name replace these. The station has its own
form, ``{station: {...}}`` (:class:`~torchreal.sim.SpaceStation` keywords)."""
