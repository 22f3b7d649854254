"""Deprecated alias of :mod:`torchreal.evaluation.figures` (goes in torchreal 0.4)."""

from torchreal._deprecated import moved
from torchreal.evaluation import figures as _target

moved(__name__, _target)
