"""Training rules for the classifier's exemplars."""

from torchreal.optim.lvq import LVQ

__all__ = ["LVQ"]
