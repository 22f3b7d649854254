r"""A structure's dominant mode, read off its own simulated response, and the window it sets.

Every window of the pipeline (the log-power features' power window, the proportional noise's
moving rms, refine's envelope) is about two periods of the response's dominant mode: long
enough to average one oscillation's power out, short beside the decay. The mode is the
structure's own, found in the response it records rather than in a linearisation about its
release, which may lie far from equilibrium (a pendulum released at a large angle swings
slower than its small-motion frequency).

The rule (:func:`dominant_frequency`): simulate the experiment once with the unknown at the
centre of its bounds (the midpoint of ``lower`` and ``upper`` at each knot, the lower bound
where the upper is unbounded: the release probe's pattern), remove the response's mean, and take
the frequency of the largest peak of its periodogram, zero-padded to
``PADDING`` (8) times the record and refined by a parabola through the peak's bin and its two
neighbours (on the log of the power, exact for a Gaussian peak). A record of duration
:math:`T` cannot tell a mode of fewer than ``MIN_PERIODS`` (4) periods in it from a drift or
a one-sided decay: such a peak is refused.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.signal

from torchreal.sim._release import probe_pattern
from torchreal.sim.structure import Structure

__all__ = ["MIN_PERIODS", "PADDING", "WINDOW_PERIODS", "default_window", "dominant_frequency"]

PADDING = 8
"""The periodogram is zero-padded to this many times the record's length."""

MIN_PERIODS = 4.0
"""A dominant mode must fit at least this many periods in the record."""

WINDOW_PERIODS = 2.0
"""The default window spans this many periods of the dominant mode."""


def _refuse(structure: Structure, detail: str) -> ValueError:
    return ValueError(
        f"cannot find a dominant mode in the response of {structure!r} (sensors "
        f"{list(structure.sensors)}): {detail}; pass the window in seconds instead "
        "(data.features.window in a training config)"
    )


def dominant_frequency(structure: Structure) -> float:
    """The frequency of the largest oscillation in ``structure``'s response, Hz.

    One simulation of the whole record at the centre of the bounds (see the module's rule).

    Args:
        structure: the structure; its sensors' mean response is analysed, over its record of
            ``num_samples`` samples every ``dt`` seconds.

    Returns:
        The peak frequency in Hz, resolved to a small fraction of ``1 / (PADDING T)``.

    Raises:
        ValueError: the response is constant, or its spectrum peaks at fewer than
            ``MIN_PERIODS`` (4) periods over the record (an over-damped or drifting response,
            no oscillation); the message names the structure and its sensors.
    """
    space = structure.parameter_space
    response = structure.simulate(probe_pattern(space.lower, space.upper))
    response = response - response.mean()
    if not np.any(response):
        raise _refuse(structure, "the response is constant")
    nfft = PADDING * response.size
    frequencies, power = scipy.signal.periodogram(
        response, fs=1.0 / structure.dt, nfft=nfft, detrend=False, window="hann"
    )
    peak = int(np.argmax(power))
    frequency = float(frequencies[peak])
    if 0 < peak < power.size - 1 and np.all(power[peak - 1 : peak + 2] > 0):
        below, at, above = np.log(power[peak - 1 : peak + 2])
        curvature = below - 2 * at + above
        if curvature < 0:
            frequency += 0.5 * (below - above) / curvature * float(frequencies[1])
    duration = structure.num_samples * structure.dt
    if frequency * duration < MIN_PERIODS:
        raise _refuse(
            structure,
            f"its spectrum peaks at {frequency:.3g} Hz, {frequency * duration:.2g} periods over "
            f"the {duration:g} s record (at least {MIN_PERIODS:g} make an oscillation): the "
            "response decays or drifts without oscillating",
        )
    return frequency


def default_window(structure: Structure, *, periods: float = WINDOW_PERIODS) -> float:
    r"""The default window of ``structure``'s features and noise models, s.

    ``periods`` periods of the dominant mode (:func:`dominant_frequency`), rounded to a whole
    number of samples: :math:`\Delta t \operatorname{round}(p / (f \Delta t))`, at least one.

    Args:
        structure: the structure.
        periods: how many periods of the dominant mode.

    Returns:
        The window in seconds, a whole number of ``structure.dt``.

    Raises:
        ValueError: no dominant mode (see :func:`dominant_frequency`), or ``periods`` not
            positive.
    """
    if not (isinstance(periods, int | float) and math.isfinite(periods) and periods > 0):
        raise ValueError(f"periods must be a positive number, received {periods!r}")
    samples = max(1, round(periods / (dominant_frequency(structure) * structure.dt)))
    # Rounded to 12 digits: 136 * 0.01 is 1.3600000000000001 in binary, 1.36 as a config says.
    return round(samples * structure.dt, 12)


@functools.cache
def deprecated_station_window() -> tuple[float, float]:
    """``(window, dt)`` of the built-in station, derived: 0.2's default of every window.

    Only the deprecated calls without a window take it (the feature layer's and
    :class:`~torchreal.data.ProportionalNoise`'s); it goes with them in torchreal 0.4. One
    simulation of the station, once per process.
    """
    from torchreal.sim.station import SpaceStation  # the built-in model, only when asked

    station = SpaceStation(nthread=1)
    return default_window(station), station.dt
