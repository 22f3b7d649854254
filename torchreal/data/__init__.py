"""Torch datasets of simulated responses, the noise models of the paper's tables, the cache.

:class:`~torchreal.data.augment.RecordAugmentation` adds a measured record's nuisances (gain,
offset, late trigger, frequency scale) to training copies.
"""

from torchreal.data.augment import RecordAugmentation
from torchreal.data.cache import CacheWarning, ResponseCache, cache_key
from torchreal.data.dataset import SimulatedResponses
from torchreal.data.noise import (
    ComposeNoise,
    GaussianNoise,
    NoiseTransform,
    ProportionalNoise,
    RandomNoise,
    snr,
)
from torchreal.data.sources import CentrePatterns, PatternSet, RandomPatterns, SmoothCurves

__all__ = [
    "CacheWarning",
    "CentrePatterns",
    "ComposeNoise",
    "GaussianNoise",
    "NoiseTransform",
    "PatternSet",
    "ProportionalNoise",
    "RandomNoise",
    "RandomPatterns",
    "RecordAugmentation",
    "ResponseCache",
    "SimulatedResponses",
    "SmoothCurves",
    "cache_key",
    "snr",
]
