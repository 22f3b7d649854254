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

A stiffness curve :math:`f(x)` at deflection amplitude X has the same first-harmonic
coefficient, the secant stiffness of harmonic balance :math:`k_{eq}(X)` (the integral above
with X for W). A linear spring k at the joints adds :math:`k\,p` to the mode's
:math:`\omega^2`; with the modes of the structure whose unknown is the linear law of slope
:math:`k_r` (:func:`~torchreal.sim.modal_analysis` with ``linear_coefficient`` :math:`k_r`:
frequency :math:`\omega_r`, participation :math:`p_r`, damping ratio :math:`\zeta_r`),

.. math::
    \omega_{eq}^2(X) = \omega_r^2 + (k_{eq}(X) - k_r)\,p_r, \qquad
    \zeta_{eq}(X) = \zeta_r\,\frac{\omega_r}{\omega_{eq}(X)},

exact for one degree of freedom and to first order in :math:`k_{eq} - k_r` otherwise (the mode
shape is held at the reference's; the modal damping :math:`2\zeta_r\omega_r` is held too).

The first-harmonic coefficient is linear in the curve's values: it is the values times the
``(K, M)`` coefficients of the knots' K hat functions. Each function here therefore takes
``(K,)`` values or a batch ``(S, K)`` of them (posterior samples) at about the cost of one.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.sim.modes import ModalAnalysis

__all__ = [
    "equivalent_damping_ratio",
    "equivalent_frequency",
    "equivalent_stiffness",
    "equivalent_viscous_damping",
    "mode_with_spring",
]


def _hat_coefficients(
    knots: NDArray[np.float64], amplitudes: NDArray[np.float64], points: int
) -> NDArray[np.float64]:
    """(K, M) the first-harmonic coefficient of each knot's hat function (the last one flat)."""
    cosine = np.cos(2 * math.pi * np.arange(int(points)) / points)
    rate = amplitudes[:, None] * cosine
    hats = np.eye(knots.size)
    rows = []
    for hat in hats:
        torque = np.sign(rate) * np.interp(np.abs(rate), np.r_[0.0, knots], np.r_[0.0, hat])
        # The trapezoid rule on a periodic integrand: the mean over the phases times 2 pi.
        rows.append(2.0 * np.mean(torque * cosine, axis=1) / amplitudes)
    return np.array(rows)


def equivalent_viscous_damping(
    knots: ArrayLike, values: ArrayLike, rate_amplitudes: ArrayLike, *, points: int = 4096
) -> NDArray[np.float64]:
    """The energy-equivalent viscous coefficient :math:`c_{eq}(W)` of a damping curve.

    Args:
        knots: ``(K,)`` knot rates, rad/s (or m/s), increasing and positive.
        values: ``(K,)`` torque (or force) at the knots, or ``([S] x K)`` curves at once; the
            curve is odd, through the origin, flat past the last knot.
        rate_amplitudes: ``(M,)`` positive rate amplitudes W.
        points: phases of the trapezoid rule.

    Returns:
        ``([S] x M)`` :math:`c_{eq}`, N m s/rad (torque over rate; N s/m for a force).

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
    if x.ndim != 1 or y.ndim not in (1, 2) or y.shape[-1:] != x.shape:
        raise ValueError(
            f"knots must be (K,) and values (K,) or (S, K) alike, received shapes {x.shape}, "
            f"{y.shape}"
        )
    if not (x[0] > 0 and np.all(np.diff(x) > 0)):
        raise ValueError(f"knots must be positive and increasing, received {x.tolist()}")
    if w.ndim != 1 or not np.all(w > 0):
        raise ValueError(f"rate_amplitudes must be (M,) positive, received {w.tolist()}")
    if int(points) != points or points < 8:
        raise ValueError(f"points must be an integer >= 8, received {points!r}")
    return y @ _hat_coefficients(x, w, int(points))


def equivalent_stiffness(
    knots: ArrayLike, values: ArrayLike, deflection_amplitudes: ArrayLike, *, points: int = 4096
) -> NDArray[np.float64]:
    """The harmonic-balance secant stiffness :math:`k_{eq}(X)` of a stiffness curve.

    The same first-harmonic coefficient as :func:`equivalent_viscous_damping`, of a curve of
    the deflection.

    Args:
        knots: ``(K,)`` knot deflections, rad (or m), increasing and positive.
        values: ``([S] x K)`` torque (or force) at the knots.
        deflection_amplitudes: ``(M,)`` positive deflection amplitudes X.
        points: phases of the trapezoid rule.

    Returns:
        ``([S] x M)`` :math:`k_{eq}`, N m/rad (N/m for a force).

    Raises:
        ValueError: as :func:`equivalent_viscous_damping`.
    """
    return equivalent_viscous_damping(knots, values, deflection_amplitudes, points=points)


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
        values: ``([S] x K)`` the curve's values there.
        rate_amplitudes: ``(M,)`` rate amplitudes W at the unknown's joint.
        modes: the structure's modes, :func:`~torchreal.sim.modal_analysis` with
            ``linear_coefficient=0`` (so that ``damping_ratios`` is the structure's own).
        mode: which mode.
        structural_ratio: :math:`\zeta_0`; default ``modes.damping_ratios[mode]``.

    Returns:
        ``([S] x M)`` the equivalent damping ratio (see the module docstring).

    Raises:
        ValueError: as :func:`equivalent_viscous_damping`, or a mode the analysis lacks.
    """
    if not 0 <= mode < modes.frequencies.size:
        raise ValueError(f"mode must lie in [0, {modes.frequencies.size}), received {mode!r}")
    omega = 2 * math.pi * float(modes.frequencies[mode])
    base = float(modes.damping_ratios[mode]) if structural_ratio is None else structural_ratio
    c_eq = equivalent_viscous_damping(knots, values, rate_amplitudes)
    return base + c_eq * float(modes.unknown_participation[mode]) / (2 * omega)


def equivalent_frequency(
    knots: ArrayLike,
    values: ArrayLike,
    deflection_amplitudes: ArrayLike,
    modes: ModalAnalysis,
    *,
    mode: int = 0,
    linear_coefficient: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""The frequency and damping ratio of one mode with a stiffness curve's equivalent spring.

    :math:`\omega_{eq}(X)` and :math:`\zeta_{eq}(X)` of the module docstring; a negative
    :math:`\omega_{eq}^2` (a softening far past the reference) gives NaN.

    Args:
        knots: ``(K,)`` knot deflections, rad (or m).
        values: ``([S] x K)`` the curve's torque (or force) there.
        deflection_amplitudes: ``(M,)`` deflection amplitudes X at the unknown's joints.
        modes: :func:`~torchreal.sim.modal_analysis` of the structure with
            ``linear_coefficient`` (the reference spring :math:`k_r`).
        mode: which mode.
        linear_coefficient: :math:`k_r`, N m/rad (N/m), the slope ``modes`` was taken at.

    Returns:
        ``(frequency ([S] x M), damping_ratio ([S] x M))``, Hz and a ratio.

    Raises:
        ValueError: as :func:`equivalent_viscous_damping`, or a mode the analysis lacks.

    Example:
        A linear spring at the reference slope leaves the mode where it is:

        >>> import types
        >>> modes = types.SimpleNamespace(
        ...     frequencies=np.array([2.0]),
        ...     damping_ratios=np.array([0.01]),
        ...     unknown_participation=np.array([1.0]),
        ... )
        >>> f, zeta = equivalent_frequency([1.0], [5.0], [0.5], modes, linear_coefficient=5.0)
        >>> f.round(12), zeta.round(12)
        (array([2.]), array([0.01]))
    """
    k_eq = equivalent_stiffness(knots, values, deflection_amplitudes)
    return mode_with_spring(k_eq, modes, mode=mode, linear_coefficient=linear_coefficient)


def mode_with_spring(
    stiffness: ArrayLike,
    modes: ModalAnalysis,
    *,
    mode: int = 0,
    linear_coefficient: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""The frequency and damping ratio of one mode with a linear spring k at the unknown's joints.

    :math:`\omega^2 = \omega_r^2 + (k - k_r)\,p_r` and :math:`\zeta = \zeta_r\,\omega_r/\omega`
    (the module docstring); both are monotone in k, so an interval of k maps to theirs.

    Args:
        stiffness: ``(...)`` spring coefficients k, N m/rad (N/m), such as
            :func:`equivalent_stiffness` gives.
        modes: :func:`~torchreal.sim.modal_analysis` with ``linear_coefficient``.
        mode: which mode.
        linear_coefficient: :math:`k_r`, the slope ``modes`` was taken at.

    Returns:
        ``(frequency, damping_ratio)``, each of ``stiffness``'s shape, Hz and a ratio; NaN
        where :math:`\omega^2 \le 0`.

    Raises:
        ValueError: a mode the analysis lacks.
    """
    if not 0 <= mode < modes.frequencies.size:
        raise ValueError(f"mode must lie in [0, {modes.frequencies.size}), received {mode!r}")
    omega = 2 * math.pi * float(modes.frequencies[mode])
    k = np.asarray(stiffness, dtype=np.float64)
    square = omega**2 + (k - linear_coefficient) * float(modes.unknown_participation[mode])
    omega_eq = np.sqrt(np.where(square > 0, square, np.nan))
    return omega_eq / (2 * math.pi), float(modes.damping_ratios[mode]) * omega / omega_eq
