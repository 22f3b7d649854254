"""Deprecated alias of :mod:`torchreal.model` (goes in torchreal 0.4)."""

from torchreal import model as _target
from torchreal._deprecated import moved

moved(__name__, _target)
