"""The MJCF models kept as package data, loaded by path."""

from importlib import resources

__all__ = ["APPENDAGE_MJCF", "STATION_MJCF"]

_ASSETS = resources.files("torchreal.sim") / "assets"

STATION_MJCF = _ASSETS / "space_station.xml"
"""The paper's Space Station Freedom (:class:`~torchreal.sim.SpaceStation`)."""

APPENDAGE_MJCF = _ASSETS / "appendage.xml"
"""A 4-DOF deployable boom with a solar panel at its tip and a nonlinear damper at its root
hinge ``root``, released from a deflection (keyframe ``released``); the tip's angular
accelerometer is ``tip_angacc``. ``configs/appendage.yaml`` trains a classifier on it."""
