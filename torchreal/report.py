"""Deprecated alias of :mod:`torchreal.training.report` (goes in torchreal 0.4)."""

from torchreal._deprecated import moved
from torchreal.training import report as _target

moved(__name__, _target)
