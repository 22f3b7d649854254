"""Checks of numeric options, shared by the structures and their descriptions."""

from torchreal._config import number

__all__ = ["number"]
