"""Deprecated alias of :mod:`torchreal.training` (goes in torchreal 0.4)."""

from torchreal import training as _target
from torchreal._deprecated import moved

moved(__name__, _target)
