r"""Nuisance parameters of a measured record: what the test adds to the structure's response.

A record measured on hardware is the structure's response seen through a sensor and a
trigger: :func:`~torchreal.inference.refine` (``nuisance=True``) fits, jointly with the knot
values, a model of the record

.. math::
    \tilde x(t_i) = g\,x_\theta(s\,t_i + \tau) + b,

with x the simulated response (a cubic spline through its samples between them) and

- ``gain`` g: the sensor's gain error (0.5 to 2);
- ``offset`` b: its offset, in the record's unit (within half the record's rms);
- ``shift`` :math:`\tau`: the trigger's offset from the release, s, sub-sample or more
  (within a quarter period of the structure's dominant mode, where it stays identifiable);
- ``frequency`` s: a frequency scale, the model error of a structure whose modes all sit a
  few per cent off (0.95 to 1.05). It scales the decay's time constants with the
  frequencies: a stiffness error of e shifts the modes by :math:`\sqrt{1+e}` and leaves the
  decay rate :math:`c/2m` of a linear damper, so its damping reads :math:`\sqrt{1+e}` too
  high (1 % for e = 2 %).

The samples a shift or a scale within the bounds could map outside the simulated record (the
first :math:`\tau_{max}` and the last :math:`\tau_{max} + (s_{max} - 1)\,T` seconds) are left
out of the fit. The Laplace posterior covers the whole vector; the knot values' band and the
class probabilities take its knot block, the marginal over the nuisances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.special import ndtri

__all__ = ["NUISANCES", "FittedNuisances", "RecordModel"]

NUISANCES = ("gain", "offset", "shift", "frequency")
"""The nuisance parameters, in the order of the fitted vector after the knot values."""

_GAIN = (0.5, 2.0)
_OFFSET = 0.5  # of the record's rms
_FREQUENCY = (0.95, 1.05)


@dataclass(frozen=True)
class RecordModel:
    """The nuisances' bounds and the samples of the record they leave in the fit.

    Attributes:
        lower: (M,) lower bounds, in :data:`NUISANCES` order (gain, offset in the record's
            unit, shift in s, frequency scale).
        upper: (M,) upper bounds.
        dt: the sampling interval, s.
        valid: (T,) the samples that stay inside the simulated record for every value within
            the bounds.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    dt: float
    valid: NDArray[np.bool_]

    @classmethod
    def for_record(cls, record: NDArray[np.float64], *, dt: float, period: float) -> RecordModel:
        """The default bounds for a record (T,) sampled at ``dt`` of a mode of ``period`` s.

        Raises:
            ValueError: the bounds leave less than half the record in the fit.
        """
        rms = math.sqrt(float(np.mean(record**2)))
        shift = max(period / 4.0, dt)
        lower = np.array([_GAIN[0], -_OFFSET * rms, -shift, _FREQUENCY[0]])
        upper = np.array([_GAIN[1], _OFFSET * rms, shift, _FREQUENCY[1]])
        t = dt * np.arange(record.size)
        end = t[-1]
        valid = (t * upper[3] + upper[2] <= end) & (t * lower[3] + lower[2] >= 0.0)
        if int(valid.sum()) < record.size // 2:
            raise ValueError(
                f"a record of {record.size} samples is too short for a shift of {shift:.3g} s "
                "and a frequency scale of 5 %: fit it without nuisances"
            )
        return cls(lower=lower, upper=upper, dt=float(dt), valid=valid)

    @property
    def num_parameters(self) -> int:
        """M."""
        return int(self.lower.size)

    def initial(
        self, simulated: NDArray[np.float64], record: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """(M,) the starting values, from a simulation (T,) and the record (T,).

        The gain and offset of the least-squares line from the simulation to the record, no
        shift, no frequency error; each clipped to its bounds.
        """
        x, y = simulated[self.valid], record[self.valid]
        design = np.column_stack([x, np.ones_like(x)])
        (gain, offset), *_ = np.linalg.lstsq(design, y, rcond=None)
        start = np.array([gain, offset, 0.0, 1.0])
        return np.clip(start, self.lower, self.upper)

    def apply(self, simulated: NDArray[np.float64], values: NDArray[np.float64]) -> NDArray[Any]:
        """The record the model predicts: (T,) from the simulation (T,) and the values (M,)."""
        return _predict(simulated, values, self.dt)


@dataclass(frozen=True)
class FittedNuisances:
    """The nuisances refine fitted, with their Laplace spread.

    Attributes:
        values: (M,) the estimates, in :data:`NUISANCES` order.
        std: (M,) their Laplace standard deviations (the whole vector's posterior).
        lower: (M,) the bounds they were fitted within.
        upper: (M,) idem.
    """

    values: NDArray[np.float64]
    std: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    def band(self, level: float = 0.9) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The central ``level`` interval of each, ``(lower (M,), upper (M,))``, in the bounds."""
        if not 0 < level < 1:
            raise ValueError(f"level must lie in (0, 1), received {level!r}")
        half = float(ndtri(0.5 + level / 2.0)) * self.std
        return (
            np.clip(self.values - half, self.lower, self.upper),
            np.clip(self.values + half, self.lower, self.upper),
        )

    def predict(self, simulated: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """The record the fit predicts, (T,), from the simulation at the fitted knot values (T,).

        Past the ends of the simulated record a shift or scale moves it to, the spline's
        extrapolation: the samples the fit left out (``RecordModel.valid``).
        """
        return _predict(simulated, self.values, dt)

    def summary(self) -> str:
        """One line: ``gain 1.1, offset 0.002, shift 0.05 s, frequency x 1.01``."""
        gain, offset, shift, frequency = (float(v) for v in self.values)
        return (
            f"gain {gain:.4g}, offset {offset:.3g}, shift {shift:.3g} s, "
            f"frequency x {frequency:.4g}"
        )

    def __getitem__(self, name: str) -> float:
        """The estimate of ``name`` (one of :data:`NUISANCES`)."""
        return float(self.values[NUISANCES.index(name)])

    def to_dict(self, level: float = 0.9) -> dict[str, dict[str, Any]]:
        """``{name: {"estimate", "lower", "upper", "std", "bounds"}}``, JSON-ready."""
        low, high = self.band(level)
        return {
            name: {
                "estimate": float(self.values[m]),
                "lower": float(low[m]),
                "upper": float(high[m]),
                "std": float(self.std[m]),
                "bounds": [float(self.lower[m]), float(self.upper[m])],
            }
            for m, name in enumerate(NUISANCES)
        }


def _predict(
    simulated: NDArray[np.float64], values: NDArray[np.float64], dt: float
) -> NDArray[np.float64]:
    gain, offset, shift, frequency = (float(v) for v in values)
    t = dt * np.arange(simulated.size)
    if shift == 0.0 and frequency == 1.0:
        moved = simulated
    else:
        moved = CubicSpline(t, simulated)(frequency * t + shift)
    return np.asarray(gain * moved + offset, dtype=np.float64)
