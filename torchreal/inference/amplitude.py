r"""What a structural-dynamics user reads off a realized curve: its mode against amplitude.

A realized curve (:func:`~torchreal.inference.refine`'s) is turned into the equivalent linear
properties of the structure's dominant mode at each amplitude of the unknown's abscissa, by
harmonic balance (:mod:`torchreal.evaluation.equivalent`):

- a damping curve gives the equivalent damping ratio :math:`\zeta_{eq}(W)` against the rate
  amplitude W; the mode's frequency is the undamped one of the structure without the unknown,
  the same at every amplitude;
- a stiffness curve gives the frequency :math:`f_{eq}(X)` against the deflection amplitude X,
  and the damping ratio the structure's own modal damping then has, :math:`\zeta_{eq}(X)`;
- a stiffness and a damping curve at the same joints (an unknown of two curves) give both
  against the deflection amplitude X: the frequency :math:`\omega_{eq}(X)` from the secant
  stiffness, the rate amplitude it makes, :math:`W(X) = \omega_{eq}(X)\,X` (the joint moves
  harmonically in the mode), and the damping ratio
  :math:`\zeta_{eq}(X) = \zeta_r\,\omega_r/\omega_{eq}(X) + c_{eq}(W(X))\,p_r /
  (2\,\omega_{eq}(X))`, exact for one degree of freedom (:mod:`torchreal.evaluation.equivalent`
  for the symbols).

The band at each amplitude is the shortest interval holding ``level`` of the same quantity over
the posterior's sampled curves (the samples of the fit's
:class:`~torchreal.inference.TruncatedGaussian`), as :meth:`~torchreal.inference.Refinement.curve`
bands the curve itself. A fit with a knot on a bound has its posterior's mass on one side of
that value: where such a knot weighs in, the band of a quantity that mixes it with other knots
may leave the estimate outside it, as the band of the curve between knots may (the estimate is
the fit's, the band the posterior's).

The dominant mode is the one nearest the frequency of the largest peak of the structure's
response (:func:`~torchreal.sim.dominant_frequency`, the mode every window is taken from).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.evaluation.equivalent import (
    equivalent_damping_ratio,
    equivalent_stiffness,
    equivalent_viscous_damping,
    mode_with_spring,
)
from torchreal.inference.posterior import shortest_interval
from torchreal.inference.refinement import Refinement
from torchreal.sim import ModalAnalysis, Structure, dominant_frequency, modal_analysis

__all__ = ["EquivalentMode", "default_amplitudes", "equivalent_mode"]

FIRST_KNOT_FRACTION = 0.05
"""The default amplitudes start at this fraction of the first knot."""


def default_amplitudes(knots: ArrayLike, count: int = 24) -> NDArray[np.float64]:
    """``count`` amplitudes, geometrically spaced from 5 % of the first knot to the last.

    Args:
        knots: ``(K,)`` the curve's knots, increasing and positive.
        count: how many amplitudes, at least 2.

    Returns:
        ``(count,)`` amplitudes, in the knots' unit.

    Example:
        >>> default_amplitudes([0.2, 1.0], count=3).round(6)
        array([0.01, 0.1 , 1.  ])
    """
    x = np.asarray(knots, dtype=np.float64)
    if x.ndim != 1 or x.size == 0 or not x[0] > 0:
        raise ValueError(f"knots must be (K,) and positive, received {x.tolist()}")
    if isinstance(count, bool) or int(count) != count or count < 2:
        raise ValueError(f"count must be an integer >= 2, received {count!r}")
    return np.geomspace(FIRST_KNOT_FRACTION * x[0], x[-1], int(count))


@dataclass(frozen=True)
class EquivalentMode:
    """The dominant mode's equivalent damping ratio and frequency against amplitude, with bands.

    Each array is ``(M,)``, at the amplitudes ``amplitude``.

    Attributes:
        unknown: ``"damping"`` (amplitudes of the rate), ``"stiffness"`` (of the deflection)
            or ``"stiffness and damping"`` (of the deflection; ``rate_amplitude`` is then the
            rate amplitude each makes).
        unit: the amplitudes' unit, SI: ``"rad/s"`` or ``"m/s"``, ``"rad"`` or ``"m"``
            (:meth:`~torchreal.sim.Structure.units`).
        mode: the mode's index in the structure's modal analysis.
        mode_frequency: its undamped frequency, Hz: without the unknown (damping), or with the
            reference spring the frequencies are taken about (stiffness).
        level: the bands' probability.
        amplitude: the amplitudes W (or X), ``unit``.
        damping_ratio: the equivalent damping ratio of the fitted curve (a fraction).
        damping_ratio_lower: its band's lower end.
        damping_ratio_upper: its band's upper end.
        frequency: the equivalent undamped frequency, Hz (``mode_frequency`` for damping).
        frequency_lower: its band's lower end, Hz.
        frequency_upper: its band's upper end, Hz.
        rate_amplitude: for a stiffness and a damping together, the rate amplitude
            :math:`W(X)` of the fitted curves at each deflection amplitude, the rate's unit;
            None otherwise.
    """

    unknown: str
    unit: str
    mode: int
    mode_frequency: float
    level: float
    amplitude: NDArray[np.float64]
    damping_ratio: NDArray[np.float64]
    damping_ratio_lower: NDArray[np.float64]
    damping_ratio_upper: NDArray[np.float64]
    frequency: NDArray[np.float64]
    frequency_lower: NDArray[np.float64]
    frequency_upper: NDArray[np.float64]
    rate_amplitude: NDArray[np.float64] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``{"damping_ratio": {...}, "frequency": {...}}``.

        Each holds ``unknown``, ``amplitude``, ``estimate``, ``lower``, ``upper`` (lists),
        ``level``, ``unit`` (the amplitudes'), ``mode`` and ``mode_frequency_hz``; ``frequency``'s
        values are in Hz; ``rate_amplitude`` where :attr:`rate_amplitude` is set.
        ``torchreal realize --refine --json`` adds both to ``refined``.
        """
        common = {
            "unknown": self.unknown,
            "amplitude": self.amplitude.tolist(),
            "unit": self.unit,
            "level": self.level,
            "mode": self.mode,
            "mode_frequency_hz": self.mode_frequency,
        }
        if self.rate_amplitude is not None:
            common["rate_amplitude"] = self.rate_amplitude.tolist()
        return {
            "damping_ratio": {
                **common,
                "estimate": self.damping_ratio.tolist(),
                "lower": self.damping_ratio_lower.tolist(),
                "upper": self.damping_ratio_upper.tolist(),
            },
            "frequency": {
                **common,
                "estimate": self.frequency.tolist(),
                "lower": self.frequency_lower.tolist(),
                "upper": self.frequency_upper.tolist(),
            },
        }


def _dominant_mode(structure: Structure, modes: ModalAnalysis) -> int:
    if modes.frequencies.size == 0:
        raise ValueError(f"{structure!r} has no flexible mode about its initial state")
    return modes.nearest(dominant_frequency(structure))


def equivalent_mode(
    structure: Structure,
    knots: ArrayLike,
    values: ArrayLike,
    samples: ArrayLike,
    *,
    level: float = 0.9,
    amplitudes: ArrayLike | None = None,
    mode: int | None = None,
) -> EquivalentMode:
    r"""The dominant mode's damping ratio and frequency against amplitude of a realized curve.

    For a fit ``r`` of :func:`~torchreal.inference.refine`: ``equivalent_mode(structure,
    r.knots, r.values, r.posterior.samples)``.

    Args:
        structure: the model's structure (``model.build_structure()``), whose unknown and
            joints the curve belongs to. For a stiffness and a damping curve together,
            ``knots``, ``values`` and ``samples`` hold both curves end to end (the fit's
            own), and ``amplitudes`` are deflection amplitudes (default from the spring's
            knots).
        knots: ``(K,)`` the curve's knots, :meth:`~torchreal.sim.Structure.units` (rad/s or
            m/s for damping, rad or m for stiffness).
        values: ``(K,)`` the fitted curve's values there (N m or N).
        samples: ``(S, K)`` curves drawn from its posterior, for the bands.
        level: the bands' probability, in (0, 1).
        amplitudes: ``(M,)`` positive amplitudes of the unknown's abscissa at its joints, the
            knots' unit; default :func:`default_amplitudes` (24, from 5 % of the first knot
            to the last).
        mode: the mode's index in :func:`~torchreal.sim.modal_analysis`'s; default the
            dominant one (see the module docstring: one simulation).

    Returns:
        EquivalentMode: the estimate and the band of each, at each amplitude.

    Raises:
        ValueError: ``level`` outside (0, 1), mismatched shapes, knots or amplitudes not
            positive, a mode the analysis lacks, or no dominant mode
            (:func:`~torchreal.sim.dominant_frequency`).
    """
    if not 0 < level < 1:
        raise ValueError(f"level must lie in (0, 1), received {level!r}")
    if len(structure.curves) > 1:
        return _stiffness_and_damping(
            structure, knots, values, samples, level=level, amplitudes=amplitudes, mode=mode
        )
    knots = np.asarray(knots, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    samples = np.asarray(samples, dtype=np.float64)
    if values.shape != knots.shape or samples.ndim != 2 or samples.shape[1:] != knots.shape:
        raise ValueError(
            f"knots (K,), values (K,) and samples (S, K) must agree, received shapes "
            f"{knots.shape}, {values.shape}, {samples.shape}"
        )
    at = default_amplitudes(knots) if amplitudes is None else np.asarray(amplitudes, float)
    if at.ndim != 1 or at.size == 0 or not np.all(at > 0):
        raise ValueError(f"amplitudes must be (M,) positive, received {at.tolist()}")
    if structure.unknown == "damping":
        modes = modal_analysis(structure)  # without the unknown: the structure's own damping
        index = _dominant_mode(structure, modes) if mode is None else mode
        ratio = equivalent_damping_ratio(knots, values, at, modes, mode=index)
        # zeta is affine (increasing) in the curve's values: its band is the samples'.
        ratio_band = shortest_interval(
            equivalent_damping_ratio(knots, samples, at, modes, mode=index), level
        )
        natural = float(modes.frequencies[index])
        frequency = np.full_like(at, natural)
        frequency_band = (frequency, frequency.copy())
    else:
        # About the fitted curve's median secant stiffness over the amplitudes, where the
        # first-order frequency shift is smallest (exact there, and for one degree of freedom).
        reference = float(np.median(equivalent_stiffness(knots, values, at)))
        modes = modal_analysis(structure, reference)
        index = _dominant_mode(structure, modes) if mode is None else mode

        def shifted(k: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            return mode_with_spring(k, modes, mode=index, linear_coefficient=reference)

        frequency, ratio = shifted(equivalent_stiffness(knots, values, at))
        # The band of the secant stiffness, linear in the values, mapped through the monotone
        # frequency and ratio: a band taken of those directly would leave an estimate on a
        # bound outside it (the square root spreads the samples piled against the bound).
        low, high = shortest_interval(equivalent_stiffness(knots, samples, at), level)
        (f_low, zeta_high), (f_high, zeta_low) = shifted(low), shifted(high)
        frequency_band, ratio_band = (f_low, f_high), (zeta_low, zeta_high)
        natural = float(modes.frequencies[index])
    abscissa, _ = structure.units()
    return EquivalentMode(
        unknown=structure.curves[0].kind,
        unit=abscissa,
        mode=int(index),
        mode_frequency=natural,
        level=float(level),
        amplitude=at,
        damping_ratio=ratio,
        damping_ratio_lower=ratio_band[0],
        damping_ratio_upper=ratio_band[1],
        frequency=frequency,
        frequency_lower=frequency_band[0],
        frequency_upper=frequency_band[1],
    )


def _stiffness_and_damping(
    structure: Structure,
    knots: ArrayLike,
    values: ArrayLike,
    samples: ArrayLike,
    *,
    level: float,
    amplitudes: ArrayLike | None,
    mode: int | None,
) -> EquivalentMode:
    """:func:`equivalent_mode` of a stiffness and a damping curve at the same joints."""
    curves, space = structure.curves, structure.parameter_space
    kinds = [curve.kind for curve in curves]
    same = set(curves[0].joints or ()) == set(curves[-1].joints or ())
    if sorted(kinds) != ["damping", "stiffness"] or not same:
        described = ", ".join(f"{c.kind} at {list(c.joints or ())}" for c in curves)
        raise ValueError(
            "the damping ratio against amplitude is given for one curve, or a stiffness and a "
            f"damping at the same joints; this unknown holds {described}"
        )
    knots = np.asarray(knots, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    samples = np.asarray(samples, dtype=np.float64)
    if (
        knots.shape != space.knots.shape
        or values.shape != knots.shape
        or samples.ndim != 2
        or samples.shape[1:] != knots.shape
    ):
        raise ValueError(
            f"knots ({space.dim},), values ({space.dim},) and samples (S, {space.dim}) must "
            f"agree, received shapes {knots.shape}, {values.shape}, {samples.shape}"
        )
    spring, damper = (space.segments[kinds.index(kind)] for kind in ("stiffness", "damping"))
    deflections, rates = knots[spring], knots[damper]
    at = default_amplitudes(deflections) if amplitudes is None else np.asarray(amplitudes, float)
    if at.ndim != 1 or at.size == 0 or not np.all(at > 0):
        raise ValueError(f"amplitudes must be (M,) positive, received {at.tolist()}")
    # The modes about the fitted spring's median secant stiffness, without the damper.
    reference = float(np.median(equivalent_stiffness(deflections, values[spring], at)))
    modes = modal_analysis(structure, [reference if kind == "stiffness" else 0.0 for kind in kinds])
    index = _dominant_mode(structure, modes) if mode is None else mode
    participation = float(modes.unknown_participation[index])
    # c_eq on a geometric grid of rate amplitudes, read at each curve's own W(X): linear in
    # the damper's values (one (K, 1024) matrix of its knots' hat functions), smooth in W,
    # constant below the first knot; within 0.02 % of c_eq itself between grid points. A W
    # past the grid (ten thousand times the last knot) reads its end.
    grid = np.geomspace(1e-3 * rates[0], 1e4 * rates[-1], 1024)
    hats = equivalent_viscous_damping(rates, np.eye(rates.size), grid)

    def mode_at(theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """(frequency, damping ratio, rate amplitude), each (..., M), of patterns (..., K)."""
        k_eq = equivalent_stiffness(deflections, theta[..., spring], at)
        frequency, structural = mode_with_spring(
            k_eq, modes, mode=index, linear_coefficient=reference
        )
        omega = 2 * np.pi * frequency
        rate = omega * at
        c_grid = np.atleast_2d(theta[..., damper] @ hats)
        c_eq = np.stack(
            [
                np.interp(np.log(r), np.log(grid), c)
                for r, c in zip(np.atleast_2d(rate), c_grid, strict=True)
            ]
        ).reshape(rate.shape)
        return frequency, structural + c_eq * participation / (2 * omega), rate

    frequency, ratio, rate = mode_at(values)
    _, drawn_ratio, _ = mode_at(samples)
    ratio_band = shortest_interval(drawn_ratio, level)
    # The frequency is the spring's alone, monotone in its secant stiffness: its band is that
    # of k_eq mapped through (a bound-pinned estimate then stays inside it, as for one curve).
    low, high = shortest_interval(equivalent_stiffness(deflections, samples[:, spring], at), level)
    frequency_band = tuple(
        mode_with_spring(k, modes, mode=index, linear_coefficient=reference)[0] for k in (low, high)
    )
    return EquivalentMode(
        unknown="stiffness and damping",
        unit=structure.units(kinds.index("stiffness"))[0],
        mode=int(index),
        mode_frequency=float(modes.frequencies[index]),
        level=float(level),
        amplitude=at,
        damping_ratio=ratio,
        damping_ratio_lower=ratio_band[0],
        damping_ratio_upper=ratio_band[1],
        frequency=frequency,
        frequency_lower=frequency_band[0],
        frequency_upper=frequency_band[1],
        rate_amplitude=rate,
    )


def refined_fields(
    refinement: Refinement, structure: Structure, level: float = 0.9
) -> tuple[dict[str, Any], EquivalentMode | None]:
    """``torchreal realize --refine --json``'s ``refined``: the fit's fields and its mode's.

    :meth:`Refinement.to_dict <torchreal.inference.Refinement.to_dict>` with
    :meth:`EquivalentMode.to_dict`'s ``damping_ratio`` and ``frequency`` added; a structure
    without a flexible or a dominant mode gets ``damping_ratio_error`` (the reason) instead,
    the fit's fields standing.

    Args:
        refinement: the fit.
        structure: the structure it was fitted on (the mode is that of the structure at the
            fitted release amplitude and stiffness scale, where those were fitted).
        level: the bands' probability, the fit's and the mode's.

    Returns:
        ``(fields, mode)``: the JSON-ready fields and the :class:`EquivalentMode` (None where
        ``damping_ratio_error`` says why not).
    """
    fields = refinement.to_dict(level)
    try:
        mode = equivalent_mode(
            refinement.fitted_structure(structure),
            refinement.knots,
            refinement.values,
            refinement.posterior.samples,
            level=level,
        )
    except ValueError as error:  # no flexible or no dominant mode: the fit still stands
        return fields | {"damping_ratio_error": str(error)}, None
    return fields | mode.to_dict(), mode
