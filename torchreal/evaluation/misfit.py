r"""The misfit test: is a fitted record explained by the model, up to its noise?

:func:`~torchreal.inference.refine` fits the knot values to a record y and leaves the
weighted residual :math:`r = w \odot (x(\hat\theta) - y)`. If the model explains the record,
r is the record's noise, and its rms s (on :math:`T - K` degrees of freedom) matches the noise
level measured independently of the fit. The test statistic is their ratio,

.. math::
    \rho = \frac{s}{\sqrt{\hat\sigma^2 + \sigma_{fit}^2}},

with:

- :math:`\hat\sigma` the noise std read from the weighted record's spectrum away from the
  structure's modes (:func:`spectral_noise_std`): Welch's estimate of the power density of
  :math:`w \odot y`, its median over the frequency bins where the fitted response
  :math:`w \odot x` holds less than a tenth of the record's power, converted to a std. A
  structure's modes occupy a few bins, so the median over the others is the noise floor;
  the modes of another structure, present in the record but not in the fit, move a median
  little unless they fill most of the spectrum. A response with power in nearly every bin
  (fewer than 8 bins under a tenth; an accelerometer on a flexible structure at a high SNR)
  takes the quarter of the bins the fit explains least instead: signal left there raises the
  estimate, so the test then errs towards accepting. (Second differences, the estimate this
  replaces, measure the signal's own curvature when a mode is sampled at few tens of
  samples per period.)
- :math:`\sigma_{fit}` the residual the fit's own resolution can leave on a record without
  noise: a step of ``tolerance`` of each knot's range, :math:`\sigma_{fit}^2 = \text{tol}^2
  \lVert J\rVert_F^2 / T` with J the weighted residual's Jacobian in the unit box.

The threshold on :math:`\rho` is set from the model's own simulations
(:func:`misfit_threshold`): clean training responses with white and proportional noise
added at SNR 100, 30, 15 and 7.5, the statistic computed at the true parameters, and the
threshold its ``1 - false_alarm`` quantile (1 % by default). The training job records it in
``calibration.json``. Noise that is not white (pink, or a sensor's drift) raises the
residual above the spectral floor and reads as a misfit: the test then says that the record
holds something the model and a white noise do not.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from scipy import signal as sps
from scipy import stats

from torchreal.data.noise import local_rms

__all__ = [
    "MISFIT_FALSE_ALARM",
    "MISFIT_SNRS",
    "misfit_ratio",
    "misfit_threshold",
    "noise_weights",
    "spectral_noise_std",
]

NoiseModel = Literal["white", "proportional"]

MISFIT_FALSE_ALARM = 0.01
"""The misfit test's default false-alarm rate on records the model explains."""
MISFIT_SNRS = (100.0, 30.0, 15.0, 7.5)
"""The SNRs of the simulated records the threshold is set on."""

# A bin is away from the modes when the fitted response holds less than this share of the
# record's power in it.
_QUIET = 0.1
# Fewer quiet bins than this give no noise estimate (a record without noise, or all signal).
_MIN_BINS = 8
# Welch's segments: at most this long, and at least 8 of them (then halved in length).
_SEGMENT = 256
# Equivalent degrees of freedom per Welch segment, Hann window at 50 % overlap (two for a
# periodogram bin, times 1 / (1 + 2 c^2) with c = 0.167 the window's overlap correlation).
_DOF_PER_SEGMENT = 2.0 / (1.0 + 2.0 * 0.167**2)


def _welch(x: NDArray[np.float64], segment: int) -> NDArray[np.float64]:
    return sps.welch(x, nperseg=segment, noverlap=segment // 2, axis=-1)[1]


def spectral_noise_std(record: ArrayLike, fitted: ArrayLike) -> float:
    """The std of a white noise in ``record``, from its spectrum away from the modes.

    Args:
        record: (T,) the (weighted) record.
        fitted: (T,) the (weighted) response the model fits to it, or the clean response.

    Returns:
        The noise std, in the record's unit (0 for a record of zeros). Where fewer than 8
        frequency bins lie away from the fitted response's power, the quarter of the bins it
        explains least stand in for them, and the estimate errs high.
    """
    record = np.asarray(record, dtype=np.float64)
    fitted = np.asarray(fitted, dtype=np.float64)
    if record.shape != fitted.shape or record.ndim != 1:
        raise ValueError(
            f"record and fitted must be (T,) of one length, received {record.shape} and "
            f"{fitted.shape}"
        )
    segment = min(_SEGMENT, max(16, record.size // 8))
    if record.size < 2 * segment:
        raise ValueError(f"a record of {record.size} samples is too short for a noise spectrum")
    power = _welch(record, segment)[1:-1]  # neither the mean nor the Nyquist bin
    if not np.any(power > 0):
        return 0.0
    explained = _welch(fitted, segment)[1:-1] / np.maximum(power, np.finfo(float).tiny)
    quiet = explained < _QUIET
    if int(quiet.sum()) < _MIN_BINS:
        # The response holds power in nearly every bin (an accelerometer on a flexible
        # structure, a record without noise): the quarter of the bins the fit explains least.
        # Signal left there reads as noise, so the estimate errs high, never low.
        quiet = np.zeros_like(quiet)
        quiet[np.argsort(explained)[: max(_MIN_BINS, explained.size // 4)]] = True
    segments = (record.size - segment) // (segment // 2) + 1
    dof = segments * _DOF_PER_SEGMENT
    # The median of a chi^2_dof / dof power estimate sits below its mean, 1, by this factor.
    median = float(stats.chi2.median(dof)) / dof
    density = float(np.median(power[quiet])) / median
    return math.sqrt(density / 2.0)  # a one-sided density at 1 sample per unit time


def noise_weights(
    record: NDArray[np.float64], noise: NoiseModel, window_samples: int
) -> NDArray[np.float64]:
    """(T,) the residual's weights under a noise model: ``1 / rms`` or ``1 / local rms``.

    White noise: one weight, the inverse of the record's rms. Proportional noise: the inverse
    of the record's moving rms over ``window_samples`` (floored at 1e-3 of its largest value).
    """
    if noise == "white":
        return np.full_like(record, 1.0 / math.sqrt(float(np.mean(record**2))))
    envelope = local_rms(torch.from_numpy(record), window_samples).numpy()
    return np.asarray(1.0 / np.maximum(envelope, 1e-3 * envelope.max()), dtype=np.float64)


def misfit_ratio(
    residual: ArrayLike,
    weighted_record: ArrayLike,
    *,
    num_parameters: int,
    jacobian: ArrayLike | None = None,
    tolerance: float = 0.0,
) -> float:
    r"""The misfit statistic :math:`\rho` of a fit (the module's equation).

    Args:
        residual: (T,) the weighted residual :math:`w \odot (x - y)` at the solution.
        weighted_record: (T,) :math:`w \odot y`.
        num_parameters: K, the fitted parameters.
        jacobian: (T, K) the weighted residual's Jacobian in the unit box, for the fit's
            resolution; None: none (the true parameters).
        tolerance: the fit's step tolerance, a fraction of each range.

    Returns:
        The ratio; ``inf`` when the record shows no noise and the fit no resolution.
    """
    residual = np.asarray(residual, dtype=np.float64)
    weighted = np.asarray(weighted_record, dtype=np.float64)
    s = math.sqrt(float(residual @ residual) / max(residual.size - int(num_parameters), 1))
    noise = spectral_noise_std(weighted, weighted + residual)
    resolution = 0.0
    if jacobian is not None:
        norm = float(np.linalg.norm(np.asarray(jacobian, dtype=np.float64)))
        resolution = tolerance * norm / math.sqrt(residual.size)
    scale = math.hypot(noise, resolution)
    return s / scale if scale > 0 else (0.0 if s == 0 else math.inf)


def misfit_threshold(
    clean: ArrayLike,
    *,
    window_samples: int,
    false_alarm: float = MISFIT_FALSE_ALARM,
    snrs: Sequence[float] = MISFIT_SNRS,
    seed: int = 0,
) -> float:
    """The misfit threshold from the model's own simulations, for a false-alarm rate.

    Each clean response gets white noise of std ``rms / snr`` and proportional noise of
    ``1 / snr`` its moving rms, at each of ``snrs``; the statistic is computed at the true
    parameters (the residual is the noise, weighted as refine weights it), and the threshold
    is its ``1 - false_alarm`` quantile over all of them.

    Args:
        clean: (N, T) clean responses of the model's structure (its training responses).
        window_samples: the proportional noise's moving-rms window, samples (the features').
        false_alarm: the share of records the model explains that the test may flag, in (0, 1).
        snrs: the SNRs of the noisy copies.
        seed: seed of the noise.

    Returns:
        The threshold on :func:`misfit_ratio`.
    """
    if not 0.0 < false_alarm < 1.0:
        raise ValueError(f"false_alarm must lie in (0, 1), received {false_alarm!r}")
    responses = np.atleast_2d(np.asarray(clean, dtype=np.float64))
    if not all(s > 0 for s in snrs) or not snrs:
        raise ValueError(f"snrs must be positive numbers, received {tuple(snrs)!r}")
    rng = np.random.default_rng(seed)
    ratios = []
    for response in responses:
        if not np.any(response):
            continue
        rms = math.sqrt(float(np.mean(response**2)))
        envelope = local_rms(torch.from_numpy(response), window_samples).numpy()
        for snr in snrs:
            for noise, std in (("white", rms / snr), ("proportional", envelope / snr)):
                record = response + std * rng.standard_normal(response.size)
                weights = noise_weights(record, noise, window_samples)  # type: ignore[arg-type]
                ratios.append(
                    misfit_ratio((response - record) * weights, record * weights, num_parameters=0)
                )
    finite = np.asarray(ratios)[np.isfinite(ratios)]
    if not finite.size:
        raise ValueError("misfit_threshold needs at least one response that moves")
    return float(np.quantile(finite, 1.0 - false_alarm))
