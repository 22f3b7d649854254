"""Deprecated alias of :mod:`torchreal.inference.realization` (goes in torchreal 0.4)."""

from torchreal._deprecated import moved
from torchreal.inference import realization as _target
from torchreal.inference.realization import realize as _call

moved(__name__, _target, _call)
