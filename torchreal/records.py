"""Deprecated alias of :mod:`torchreal.inference.records` (goes in torchreal 0.4)."""

from torchreal._deprecated import moved
from torchreal.inference import records as _target

moved(__name__, _target)
