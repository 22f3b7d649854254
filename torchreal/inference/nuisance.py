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

These four are the default set (:data:`NUISANCES`). Two more change the simulation itself
and are simulated, not applied to it (:meth:`~torchreal.sim.Structure.perturbed`), each
Jacobian column one simulation more:

- ``amplitude`` a: the release's amplitude, its departure from the static equilibrium scaled
  by a (0.5 to 2); started from the record's own level: the ratio of its peak to the
  simulation's over the first period. For a linear structure it is the gain, so the two are
  fitted together only where the unknown's nonlinearity tells them apart; the default set
  leaves it out (``nuisance=["amplitude", "offset", "shift"]`` for a calibrated sensor and an
  uncertain release).
- ``stiffness`` s: the model-error group a config names (``model_error: {stiffness: [JOINT,
  ...]}`` in ``data.structure``): those joints' springs scaled by s (0.9 to 1.1 unless the
  config says); it replaces the frequency scale in the default set where a config names it.
  Unlike the frequency scale it leaves the damping's decay rate where the springs leave it.

The release's phase is the shift: a structure released from rest enters its decay at phase
:math:`2\pi\tau / T` of its dominant mode, and a separate phase would be the same degree of
freedom twice (with the amplitude, a shift of a damped mode is a phase and an amplitude). The
report gives it in degrees beside the shift (``"phase"``).

The samples a shift or a scale within the bounds could map outside the simulated record (the
first :math:`\tau_{max}` and the last :math:`\tau_{max} + (s_{max} - 1)\,T` seconds) are left
out of the fit. The Laplace posterior covers the whole vector; the knot values' band and the
class probabilities take its knot block, the marginal over the nuisances.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.special import ndtri

from torchreal.sim import Structure
from torchreal.sim._perturb import STIFFNESS_BOUNDS

__all__ = [
    "ALL_NUISANCES",
    "NUISANCES",
    "SIMULATED",
    "STIFFNESS_BOUNDS",
    "FittedNuisances",
    "RecordModel",
    "nuisance_names",
]

NUISANCES = ("gain", "offset", "shift", "frequency")
"""The default nuisance parameters, in the order of the fitted vector after the knot values."""

SIMULATED = ("amplitude", "stiffness")
"""The nuisances that change the simulation (each a structure of its own, simulated)."""

ALL_NUISANCES = NUISANCES + SIMULATED
"""Every nuisance refine can fit, in the order a fitted vector holds those it fits."""

_GAIN = (0.5, 2.0)
_OFFSET = 0.5  # of the record's rms
_FREQUENCY = (0.95, 1.05)
_AMPLITUDE = (0.5, 2.0)
_NEUTRAL = {"gain": 1.0, "offset": 0.0, "shift": 0.0, "frequency": 1.0}


def nuisance_names(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` checked and put in :data:`ALL_NUISANCES` order.

    Raises:
        ValueError: an unknown name, a repeated one, or none.
    """
    names = [names] if isinstance(names, str) else list(names)
    unknown = [name for name in names if name not in ALL_NUISANCES]
    if unknown:
        raise ValueError(f"nuisance: unknown {unknown}; the nuisances are {list(ALL_NUISANCES)}")
    if not names:
        raise ValueError(f"nuisance names no nuisance; the nuisances are {list(ALL_NUISANCES)}")
    if len(set(names)) != len(names):
        raise ValueError(f"nuisance must name each nuisance at most once, received {names}")
    return tuple(name for name in ALL_NUISANCES if name in names)


@dataclass(frozen=True)
class RecordModel:
    """The nuisances' bounds and the samples of the record they leave in the fit.

    Attributes:
        lower: (M,) lower bounds, in ``names`` order (gain, offset in the record's unit,
            shift in s, frequency scale, release amplitude, stiffness scale).
        upper: (M,) upper bounds.
        dt: the sampling interval, s.
        valid: (T,) the samples that stay inside the simulated record for every value within
            the bounds.
        names: the nuisances fitted, a part of :data:`ALL_NUISANCES` in its order.
        period: the dominant mode's period the shift's bound comes from, s.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    dt: float
    valid: NDArray[np.bool_]
    names: tuple[str, ...] = NUISANCES
    period: float | None = None

    @classmethod
    def for_record(
        cls,
        record: NDArray[np.float64],
        *,
        dt: float,
        period: float,
        names: Sequence[str] = NUISANCES,
        stiffness: tuple[float, float] = STIFFNESS_BOUNDS,
    ) -> RecordModel:
        """The default bounds for a record (T,) sampled at ``dt`` of a mode of ``period`` s.

        Args:
            record: (T,) the record.
            dt: its sampling interval, s.
            period: the dominant mode's period, s.
            names: the nuisances to fit (:func:`nuisance_names`).
            stiffness: the stiffness scale's bounds.

        Raises:
            ValueError: the bounds leave less than half the record in the fit.
        """
        names = nuisance_names(names)
        rms = math.sqrt(float(np.mean(record**2)))
        shift = max(period / 4.0, dt)
        bounds = {
            "gain": _GAIN,
            "offset": (-_OFFSET * rms, _OFFSET * rms),
            "shift": (-shift, shift),
            "frequency": _FREQUENCY,
            "amplitude": _AMPLITUDE,
            "stiffness": (float(stiffness[0]), float(stiffness[1])),
        }
        lower = np.array([bounds[name][0] for name in names])
        upper = np.array([bounds[name][1] for name in names])
        t = dt * np.arange(record.size)
        end = t[-1]
        low_shift, high_shift = bounds["shift"] if "shift" in names else (0.0, 0.0)
        low_scale, high_scale = bounds["frequency"] if "frequency" in names else (1.0, 1.0)
        valid = (t * high_scale + high_shift <= end) & (t * low_scale + low_shift >= 0.0)
        if int(valid.sum()) < record.size // 2:
            raise ValueError(
                f"a record of {record.size} samples is too short for a shift of {shift:.3g} s "
                "and a frequency scale of 5 %: fit it without nuisances"
            )
        return cls(
            lower=lower, upper=upper, dt=float(dt), valid=valid, names=names, period=float(period)
        )

    @property
    def num_parameters(self) -> int:
        """M."""
        return int(self.lower.size)

    def initial(
        self, simulated: NDArray[np.float64], record: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """(M,) the starting values, from a simulation (T,) and the record (T,).

        The gain and offset of the least-squares line from the simulation to the record, no
        shift, no frequency or stiffness error; the release amplitude from the record's peak
        over the first period against the simulation's (the line's slope, where the gain is
        not fitted, and the gain then what the amplitude leaves); each clipped to its bounds.
        """
        x, y = simulated[self.valid], record[self.valid]
        design = np.column_stack([x, np.ones_like(x)])
        (gain, offset), *_ = np.linalg.lstsq(design, y, rcond=None)
        start = {"gain": gain, "offset": offset, "shift": 0.0, "frequency": 1.0, "stiffness": 1.0}
        if "amplitude" in self.names:
            amplitude = gain
            if "gain" in self.names:
                first = max(1, round((self.period or 0.0) / self.dt))
                peak = float(np.abs(simulated[:first]).max())
                amplitude = float(np.abs(record[:first] - offset).max()) / peak if peak else 1.0
                start["gain"] = gain / amplitude if amplitude else gain
            start["amplitude"] = amplitude
        values = np.array([start[name] for name in self.names], dtype=np.float64)
        return np.clip(values, self.lower, self.upper)

    def simulated(self, values: NDArray[np.float64]) -> tuple[float, float]:
        """``(amplitude, stiffness)`` of ``values`` (M,): what the simulation is run with."""
        pick = dict(zip(self.names, (float(v) for v in values), strict=True))
        return pick.get("amplitude", 1.0), pick.get("stiffness", 1.0)

    def apply(self, simulated: NDArray[np.float64], values: NDArray[np.float64]) -> NDArray[Any]:
        """The record the model predicts: (T,) from the simulation (T,) and the values (M,).

        The simulation is already the one at the values' amplitude and stiffness.
        """
        return _predict(simulated, _record_part(self.names, values), self.dt)


def _record_part(names: Sequence[str], values: NDArray[np.float64]) -> tuple[float, ...]:
    """(gain, offset, shift, frequency) of ``values``, the neutral value of those not fitted."""
    pick = dict(zip(names, (float(v) for v in values), strict=True))
    return tuple(pick.get(name, neutral) for name, neutral in _NEUTRAL.items())


@dataclass(frozen=True)
class FittedNuisances:
    """The nuisances refine fitted, with their Laplace spread.

    Attributes:
        values: (M,) the estimates, in ``names`` order.
        std: (M,) their Laplace standard deviations (the whole vector's posterior).
        lower: (M,) the bounds they were fitted within.
        upper: (M,) idem.
        names: which nuisances, in :data:`ALL_NUISANCES` order (default :data:`NUISANCES`).
        period: the dominant mode's period, s, that gives the shift as the release's phase.
    """

    values: NDArray[np.float64]
    std: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    names: tuple[str, ...] = NUISANCES
    period: float | None = None
    joints: tuple[str, ...] | None = None
    """The joints whose springs the stiffness scale scales (None: every joint with one)."""

    def perturb(self, structure: Structure) -> Structure:
        """``structure`` at the fitted release amplitude and stiffness scale.

        The structure the fit simulated; ``structure`` itself where neither was fitted.
        """
        pick = dict(zip(self.names, (float(v) for v in self.values), strict=True))
        if "amplitude" not in pick and "stiffness" not in pick:
            return structure
        return structure.perturbed(
            release=pick.get("amplitude", 1.0),
            stiffness=pick.get("stiffness", 1.0),
            joints=self.joints,
        )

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

        The simulation is the fitted structure's (:meth:`perturb`) where an amplitude or a
        stiffness was fitted. Past the ends of the simulated record a shift or scale moves it
        to, the spline's extrapolation: the samples the fit left out (``RecordModel.valid``).
        """
        return _predict(simulated, _record_part(self.names, self.values), dt)

    def summary(self) -> str:
        """One line: ``gain 1.1, offset 0.002, shift 0.05 s, frequency x 1.01``."""
        parts = []
        for name, value in zip(self.names, (float(v) for v in self.values), strict=True):
            if name in ("gain", "offset"):
                parts.append(f"{name} {value:.4g}" if name == "gain" else f"{name} {value:.3g}")
            elif name == "shift":
                parts.append(f"shift {value:.3g} s")
            else:
                parts.append(f"{name} x {value:.4g}")
        return ", ".join(parts)

    def __getitem__(self, name: str) -> float:
        """The estimate of ``name`` (one of :attr:`names`)."""
        if name not in self.names:
            raise KeyError(f"{name!r} was not fitted; the fitted nuisances are {self.names}")
        return float(self.values[self.names.index(name)])

    def to_dict(self, level: float = 0.9) -> dict[str, dict[str, Any]]:
        """``{name: {"estimate", "lower", "upper", "std", "bounds"}}``, JSON-ready.

        With a period and a fitted shift, also ``"phase"``: the shift as the release's phase
        of the dominant mode, degrees (``"of": "shift"``; not a parameter of its own).
        """
        low, high = self.band(level)
        out: dict[str, dict[str, Any]] = {
            name: {
                "estimate": float(self.values[m]),
                "lower": float(low[m]),
                "upper": float(high[m]),
                "std": float(self.std[m]),
                "bounds": [float(self.lower[m]), float(self.upper[m])],
            }
            for m, name in enumerate(self.names)
        }
        if self.period and "shift" in out:
            degrees = 360.0 / self.period
            out["phase"] = {
                key: ([degrees * v for v in value] if isinstance(value, list) else degrees * value)
                for key, value in out["shift"].items()
            } | {"of": "shift"}
        return out


def _predict(
    simulated: NDArray[np.float64], values: Sequence[float], dt: float
) -> NDArray[np.float64]:
    gain, offset, shift, frequency = (float(v) for v in values)
    t = dt * np.arange(simulated.size)
    if shift == 0.0 and frequency == 1.0:
        moved = simulated
    else:
        moved = CubicSpline(t, simulated)(frequency * t + shift)
    return np.asarray(gain * moved + offset, dtype=np.float64)
