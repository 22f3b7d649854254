"""Deprecated alias of :mod:`torchreal.inference` (goes in torchreal 0.4)."""

import torchreal.inference as _target
from torchreal._deprecated import moved
from torchreal.inference import refine as _call

moved(__name__, _target, _call)
