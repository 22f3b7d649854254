r"""The equivalent viscous damping of a damping curve, and the damping ratio it gives one mode.

A hinge whose damping torque is the odd curve :math:`f(w)` (piecewise linear through the knots,
flat past the last, :mod:`torchreal.sim.elements`) and whose rate oscillates as
:math:`w = W\cos\theta` dissipates per cycle

.. math::
    E(W) = \oint f(w)\,w\,\mathrm{d}t = \frac{1}{\omega}\int_0^{2\pi} f(W\cos\theta)\,
    W\cos\theta\,\mathrm{d}\theta .

A viscous damper :math:`c\,w` dissipates :math:`\pi c W^2/\omega`; the energy-equivalent
coefficient at rate amplitude W (harmonic balance, first harmonic) is therefore

.. math::
    c_{eq}(W) = \frac{1}{\pi W}\int_0^{2\pi} f(W\cos\theta)\cos\theta\,\mathrm{d}\theta ,

independent of :math:`\omega`, and exactly c for :math:`f = c\,w`. The integral is taken by the
trapezoid rule on ``points`` equally spaced phases, exact for a trigonometric polynomial of
degree below ``points`` and of error :math:`O(\text{points}^{-2})` at the curve's kinks.

For one mode of angular frequency :math:`\omega` whose mass-normalised shape moves the joints
of the unknown by :math:`\phi_j` (:attr:`~torchreal.sim.modes.ModalAnalysis.unknown_participation`
:math:`p = \sum_j\phi_j^2`), a linear damper c adds :math:`c\,p/(2\omega)` to the mode's damping
ratio, so the curve's equivalent damping ratio at rate amplitude W is

.. math::
    \zeta_{eq}(W) = \zeta_0 + \frac{c_{eq}(W)\,p}{2\omega},

with :math:`\zeta_0` the mode's damping without the unknown (the structure's own).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.sim.modes import ModalAnalysis

__all__ = ["equivalent_damping_ratio", "equivalent_viscous_damping"]


def equivalent_viscous_damping(
    knots: ArrayLike, values: ArrayLike, rate_amplitudes: ArrayLike, *, points: int = 4096
) -> NDArray[np.float64]:
    """The energy-equivalent viscous coefficient :math:`c_{eq}(W)` of a damping curve.

    Args:
        knots: ``(K,)`` knot rates, rad/s (or m/s), increasing and positive.
        values: ``(K,)`` torque (or force) at the knots; the curve is odd, through the origin,
            flat past the last knot.
        rate_amplitudes: ``(M,)`` positive rate amplitudes W.
        points: phases of the trapezoid rule.

    Returns:
        ``(M,)`` :math:`c_{eq}`, N m s/rad (torque over rate).

    Raises:
        ValueError: mismatched shapes, knots not increasing and positive, or an amplitude
            not positive.

    Example:
        >>> equivalent_viscous_damping([1.0, 2.0], [3.0, 6.0], [0.5, 1.5]).round(12)
        array([3., 3.])
    """
    x = np.asarray(knots, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    w = np.asarray(rate_amplitudes, dtype=np.float64)
    if x.ndim != 1 or y.shape != x.shape:
        raise ValueError(
            f"knots and values must be (K,) alike, received shapes {x.shape}, {y.shape}"
        )
    if not (x[0] > 0 and np.all(np.diff(x) > 0)):
        raise ValueError(f"knots must be positive and increasing, received {x.tolist()}")
    if w.ndim != 1 or not np.all(w > 0):
        raise ValueError(f"rate_amplitudes must be (M,) positive, received {w.tolist()}")
    if int(points) != points or points < 8:
        raise ValueError(f"points must be an integer >= 8, received {points!r}")
    cosine = np.cos(2 * math.pi * np.arange(int(points)) / points)
    rate = w[:, None] * cosine
    torque = np.sign(rate) * np.interp(np.abs(rate), np.r_[0.0, x], np.r_[0.0, y])
    # The trapezoid rule on a periodic integrand: the mean over the phases times 2 pi.
    return 2.0 * np.mean(torque * cosine, axis=1) / w


def equivalent_damping_ratio(
    knots: ArrayLike,
    values: ArrayLike,
    rate_amplitudes: ArrayLike,
    modes: ModalAnalysis,
    *,
    mode: int = 0,
    structural_ratio: float | None = None,
) -> NDArray[np.float64]:
    r"""The damping ratio of one mode with the curve's equivalent damper, :math:`\zeta_{eq}(W)`.

    Args:
        knots: ``(K,)`` knot rates.
        values: ``(K,)`` the curve's values there.
        rate_amplitudes: ``(M,)`` rate amplitudes W at the unknown's joint.
        modes: the structure's modes, :func:`~torchreal.sim.modal_analysis` with
            ``linear_coefficient=0`` (so that ``damping_ratios`` is the structure's own).
        mode: which mode.
        structural_ratio: :math:`\zeta_0`; default ``modes.damping_ratios[mode]``.

    Returns:
        ``(M,)`` the equivalent damping ratio (see the module docstring).

    Raises:
        ValueError: as :func:`equivalent_viscous_damping`, or a mode the analysis lacks.
    """
    if not 0 <= mode < modes.frequencies.size:
        raise ValueError(f"mode must lie in [0, {modes.frequencies.size}), received {mode!r}")
    omega = 2 * math.pi * float(modes.frequencies[mode])
    base = float(modes.damping_ratios[mode]) if structural_ratio is None else structural_ratio
    c_eq = equivalent_viscous_damping(knots, values, rate_amplitudes)
    return base + c_eq * float(modes.unknown_participation[mode]) / (2 * omega)
