"""Deprecated alias of :mod:`torchreal.lightning.job` (goes in torchreal 0.4)."""

from torchreal._deprecated import moved
from torchreal.lightning import job as _target

moved(__name__, _target)
