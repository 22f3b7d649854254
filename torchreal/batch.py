"""Deprecated alias of :mod:`torchreal.inference.many` (goes in torchreal 0.4)."""

from torchreal._deprecated import moved
from torchreal.inference import many as _target

moved(__name__, _target)
