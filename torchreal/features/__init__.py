"""Feature extraction from vibration responses (section III.D of the paper)."""

from torchreal.features.log_power_decay import (
    LogPowerDecay,
    log_power_decay,
    log_power_features,
    sample_indices,
)
from torchreal.features.waveform import WaveformComponents

__all__ = [
    "LogPowerDecay",
    "log_power_decay",
    "log_power_features",
    "sample_indices",
    "WaveformComponents",
]
