r"""A model-free baseline: damping and frequency against amplitude from the Hilbert transform.

For a decay dominated by one mode, the analytic signal :math:`z = x + i\,\mathcal{H}[x]`
(``scipy.signal.hilbert``) gives the instantaneous envelope :math:`A = |z|` and phase
:math:`\varphi = \arg z`. With the decay rate :math:`\sigma = -\mathrm{d}\ln A/\mathrm{d}t` and
the instantaneous (damped) angular frequency :math:`\omega_d = \mathrm{d}\varphi/\mathrm{d}t`,
the equivalent damping ratio is

.. math::
    \zeta = \frac{\sigma}{\sqrt{\sigma^2 + \omega_d^2}},

exact for a linear oscillator (:math:`\sigma = \zeta\omega_n`,
:math:`\omega_d = \omega_n\sqrt{1-\zeta^2}`), and for a weakly nonlinear one the ratio at the
amplitude A (Feldman's FREEVIB without its stiffness half).

**Smoothing.** Both derivatives are the slopes of moving least-squares lines over ``periods``
periods of the median frequency (a Savitzky-Golay filter of order 1): over whole periods the
envelope's and the phase's ripple at twice the frequency (a second mode, noise, the asymmetry
of a nonlinear cycle) averages out. ``A`` is the moving mean of :math:`\ln A` over the same
window. **Trimming.** The transform's end effects reach a few periods into the record, and the
window half of one: ``trim_periods`` periods are dropped at each end, and every sample whose
envelope is below ``min_amplitude``, and every sample whose frequency departs from the median
frequency by more than ``frequency_tolerance`` (a beat's minimum). Below a tenth of the
largest envelope kept, the first such sample ends the decay: there the record has reached its
floor (noise, a drift, a slow rigid motion) and its phase no longer advances at the mode's
rate. The median frequency is taken over the samples whose
envelope is above both ``min_amplitude`` and 1 % of its largest value.

Several modes beat in the envelope and the phase; the estimate then follows neither mode, which
is what it gets wrong on the station (``benchmarks/hilbert.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import hilbert, savgol_filter

__all__ = ["HilbertDamping", "hilbert_damping"]


@dataclass(frozen=True)
class HilbertDamping:
    """Damping and frequency against amplitude, each ``(M,)``, in time order.

    Attributes:
        time: s from the record's first sample.
        amplitude: the smoothed envelope, the record's unit.
        frequency: the instantaneous (damped) frequency, Hz.
        damping_ratio: the equivalent damping ratio (see the module docstring).
    """

    time: NDArray[np.float64]
    amplitude: NDArray[np.float64]
    frequency: NDArray[np.float64]
    damping_ratio: NDArray[np.float64]

    def at(self, amplitudes: ArrayLike) -> NDArray[np.float64]:
        """The damping ratio at ``amplitudes`` ``(K,)``, interpolated on the amplitude.

        Raises:
            ValueError: an amplitude outside the range the record covers.
        """
        a = np.asarray(amplitudes, dtype=np.float64)
        order = np.argsort(self.amplitude)
        low, high = float(self.amplitude.min()), float(self.amplitude.max())
        if a.size and (a.min() < low or a.max() > high):
            raise ValueError(
                f"amplitudes must lie in the record's range [{low:.6g}, {high:.6g}], received "
                f"[{float(a.min()):.6g}, {float(a.max()):.6g}]"
            )
        return np.interp(a, self.amplitude[order], self.damping_ratio[order])


def hilbert_damping(
    record: ArrayLike,
    dt: float,
    *,
    periods: float = 2.0,
    trim_periods: float = 3.0,
    min_amplitude: float = 0.0,
    frequency_tolerance: float = 0.2,
) -> HilbertDamping:
    """The Hilbert-transform estimate of damping against amplitude of a one-mode decay.

    Args:
        record: ``(T,)`` the decay, without offset, every ``dt``.
        dt: its sampling interval, s.
        periods: the smoothing window, in periods of the median frequency.
        trim_periods: periods dropped at each end.
        min_amplitude: drop the samples whose envelope is below this (the noise floor).
        frequency_tolerance: end the decay where the frequency leaves the median's band of
            this relative width.

    Returns:
        HilbertDamping: time, amplitude, frequency and damping ratio of the samples kept.

    Raises:
        ValueError: a record not ``(T,)`` or not finite, a bad ``dt`` or option, or one that
            keeps no sample after trimming (too short for ``trim_periods``).

    Example:
        >>> t = 0.01 * np.arange(4000)
        >>> wn, zeta = 2 * np.pi * 1.5, 0.02
        >>> x = np.exp(-zeta * wn * t) * np.cos(wn * np.sqrt(1 - zeta**2) * t)
        >>> bool(abs(np.median(hilbert_damping(x, 0.01).damping_ratio) / zeta - 1) < 0.01)
        True
    """
    x = np.asarray(record, dtype=np.float64)
    if x.ndim != 1 or x.size < 16:
        raise ValueError(f"record must be (T,) with T >= 16, received shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError("record must be finite")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, received {dt!r}")
    options = (
        ("periods", periods),
        ("trim_periods", trim_periods),
        ("frequency_tolerance", frequency_tolerance),
    )
    for name, value in options:
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive, received {value!r}")
    analytic = hilbert(x)
    envelope = np.abs(analytic)
    phase = np.unwrap(np.angle(analytic))
    # The mode's frequency, where the decay stands above the floor and 1 % of its peak:
    # past the floor the noise's phase runs at any rate.
    strong = envelope[1:] >= max(min_amplitude, 0.01 * float(envelope.max()))
    omega = float(np.median(np.diff(phase)[strong])) / dt if strong.any() else 0.0
    if not omega > 0:
        raise ValueError("record has no oscillation: its phase does not advance")
    period = 2 * math.pi / omega / dt  # samples
    window = max(5, 2 * round(periods * period / 2) + 1)
    if window >= x.size:
        raise ValueError(
            f"record of {x.size} samples is shorter than the smoothing window, {window} samples "
            f"({periods:g} periods of {period * dt:.4g} s)"
        )
    log_envelope = np.log(np.maximum(envelope, np.finfo(np.float64).tiny))
    rate = -savgol_filter(log_envelope, window, 1, deriv=1, delta=dt)
    frequency = savgol_filter(phase, window, 1, deriv=1, delta=dt)
    amplitude = np.exp(savgol_filter(log_envelope, window, 1))
    trim = math.ceil(trim_periods * period)
    keep = np.zeros(x.size, dtype=bool)
    keep[trim : x.size - trim] = True
    keep &= amplitude >= min_amplitude
    off = np.abs(frequency / omega - 1.0) > frequency_tolerance
    tail = np.flatnonzero(keep & off & (amplitude < 0.1 * float(amplitude[keep].max(initial=0))))
    keep &= ~off
    if tail.size:
        keep[tail[0] :] = False
    if not keep.any():
        raise ValueError(
            f"no sample kept: {x.size} samples, {trim} trimmed at each end ({trim_periods:g} "
            f"periods), envelope under min_amplitude={min_amplitude!r} or frequency off its "
            f"median by more than frequency_tolerance={frequency_tolerance!r} elsewhere"
        )
    zeta = rate / np.hypot(rate, frequency)
    return HilbertDamping(
        time=dt * np.flatnonzero(keep).astype(np.float64),
        amplitude=amplitude[keep],
        frequency=frequency[keep] / (2 * math.pi),
        damping_ratio=zeta[keep],
    )
