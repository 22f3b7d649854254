r"""The Bayes decision under an emulator of the response, built from the design's simulations.

Under white noise of std :math:`\sigma` and a uniform prior on the space, the Bayes decision is
the class holding most of the posterior's mass,
:math:`p(\theta \mid y) \propto \exp(-\lVert y - x(\theta) \rVert^2 / 2\sigma^2)` on the box
(:mod:`torchreal.evaluation.bayes`). It needs the response :math:`x(\theta)` anywhere in the
box, which the simulator gives one run at a time. :class:`EmulatedLikelihood` instead
interpolates the responses the dichotomy has already simulated, with no simulation once fit:

- the responses on their leading principal components (all but ``energy`` of their variance,
  at most ``max_components``): every emulated response lies in their span, so a record's part
  outside it is the same for every pattern and drops out of the decision;
- the components as a thin-plate-spline interpolant of the knot values in unit coordinates
  (:class:`scipy.interpolate.RBFInterpolator`), each knot's axis scaled by how strongly the
  responses follow it (a linear fit's slope, relative to the strongest), so that two patterns
  that differ only in a knot the responses barely follow are as near one another for the
  spline as their responses are;
- the posterior on a dense Sobol set of ``points`` in the box, each class's mass summed;
  where that posterior is sharper than the set (an effective sample size under
  :data:`LOCAL_BELOW`), on ``local_points`` about its best point instead, in a box of
  :data:`LOCAL_REACH` spacings of the dense set, twice, the second half as wide.

The noise std is the record's residual against its best emulated response unless given.
A record outside the space's responses still gets a class; the emulator does not say how
well it fits (:func:`~torchreal.inference.realize`'s reject flag does).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import RBFInterpolator
from scipy.special import logsumexp
from scipy.stats import qmc

from torchreal.model.manifest import EMULATOR_ARRAYS, emulator_mismatch
from torchreal.patterns import Partition, PiecewiseLinearSpace

__all__ = ["LOCAL_BELOW", "LOCAL_REACH", "EmulatedLikelihood"]

LOCAL_BELOW = 64.0
"""The effective sample size of the dense set's weights below which the decision is local."""
LOCAL_REACH = 2.0
"""The local box's half-width, in spacings of the dense set (``points ** (-1 / K)``)."""
_CHUNK = 4096  # dense points emulated at once
_RECORDS = 64  # records decided at once: (64, points) distances


@dataclass(frozen=True, eq=False)
class EmulatedLikelihood:
    """The Bayes decision with the response emulated from simulated patterns (module docstring).

    Build it with :meth:`fit`, or with :meth:`from_arrays` from :meth:`compress`'s arrays (a
    model directory's ``emulator.npz``). ``predict(records)`` gives the classes,
    ``log_masses(records)`` the log posterior mass of each class.
    """

    partition: Partition
    mean: NDArray[np.float64]  # (T,) the responses' mean
    basis: NDArray[np.float64]  # (r, T) their leading principal directions
    active: NDArray[np.int64]  # the knots of nonzero width
    scale: NDArray[np.float64]  # (k,) each active knot's axis scale
    spline: RBFInterpolator  # scaled unit coordinates (M, k) -> components (M, r)
    points: NDArray[np.float64]  # (M, k) the dense set, unit coordinates of the active knots
    components: NDArray[np.float64]  # (M, r) their emulated responses
    classes: NDArray[np.int64]  # (M,) their classes
    local: NDArray[np.float64]  # (L, k) the local set in [0, 1]^k

    @classmethod
    def fit(
        cls,
        partition: Partition,
        patterns: ArrayLike,
        responses: ArrayLike,
        *,
        points: int = 1 << 17,
        local_points: int = 2048,
        energy: float = 1e-7,
        max_components: int = 96,
        seed: int = 0,
    ) -> EmulatedLikelihood:
        """Fit the emulator on simulated ``patterns`` ``(N, K)`` and ``responses`` ``(N, T)``.

        :meth:`compress`, then :meth:`from_arrays`.

        Args:
            partition: the classes; ``patterns`` are knot values of its space.
            patterns: the simulated knot values, N >= k + 2 of them (k the knots of nonzero
                width).
            responses: their clean responses, sensors concatenated along T.
            points: the dense set's size (a power of two keeps Sobol's balance).
            local_points: the local set's size.
            energy: the share of the responses' variance the components may leave out.
            max_components: the most components kept.
            seed: the Sobol sets' scrambling.

        Raises:
            ValueError: shapes that do not match, too few patterns, non-finite values, or
                options out of range.
        """
        arrays = cls.compress(
            partition, patterns, responses, energy=energy, max_components=max_components
        )
        return cls.from_arrays(
            partition, arrays, points=points, local_points=local_points, seed=seed
        )

    @staticmethod
    def compress(
        partition: Partition,
        patterns: ArrayLike,
        responses: ArrayLike,
        *,
        energy: float = 1e-7,
        max_components: int = 96,
    ) -> dict[str, NDArray[np.float64]]:
        """What the emulator is built from: the patterns and their responses' components.

        Returns:
            ``patterns`` ``(N, K)``, the responses' ``mean`` ``(T,)``, their leading principal
            directions ``basis`` ``(r, T)`` and each response's ``components`` ``(N, r)``:
            the model directory's ``emulator.npz``.
        """
        theta = np.asarray(patterns, dtype=np.float64)
        x = np.asarray(responses, dtype=np.float64)
        space = partition.space
        if theta.ndim != 2 or theta.shape[1] != space.dim:
            raise ValueError(
                f"patterns must have shape (N, {space.dim}), received shape {list(theta.shape)}"
            )
        if x.ndim != 2 or x.shape[0] != theta.shape[0]:
            raise ValueError(
                f"responses must have shape ({theta.shape[0]}, T), received shape {list(x.shape)}"
            )
        if not (np.isfinite(theta).all() and np.isfinite(x).all()):
            raise ValueError("patterns and responses must be finite")
        if (
            isinstance(max_components, bool)
            or int(max_components) != max_components
            or max_components < 1
        ):
            raise ValueError(f"max_components must be an integer >= 1, received {max_components!r}")
        if not 0.0 <= energy < 1.0:
            raise ValueError(f"energy must lie in [0, 1), received {energy!r}")
        mean = x.mean(axis=0)
        _, singular, vt = np.linalg.svd(x - mean, full_matrices=False)
        power = singular**2
        kept = np.cumsum(power) / max(float(power.sum()), np.finfo(float).tiny)
        rank = min(int(np.searchsorted(kept, 1.0 - energy)) + 1, int(max_components), vt.shape[0])
        basis = vt[:rank]
        return {
            "patterns": theta,
            "mean": mean,
            "basis": basis,
            "components": (x - mean) @ basis.T,
        }

    @classmethod
    def from_arrays(
        cls,
        partition: Partition,
        arrays: Mapping[str, NDArray[np.float64]],
        *,
        points: int = 1 << 17,
        local_points: int = 2048,
        seed: int = 0,
    ) -> EmulatedLikelihood:
        """The emulator of :meth:`compress`'s arrays (a model directory's ``emulator.npz``).

        Raises:
            ValueError: arrays missing, of other shapes, or not finite; too few patterns.
        """
        missing = sorted(set(EMULATOR_ARRAYS) - set(arrays))
        if missing:
            raise ValueError(f"the emulator's arrays lack {', '.join(missing)}")
        space = partition.space
        mismatch = emulator_mismatch(arrays, space.dim)
        if mismatch is not None:
            name, shape, expected = mismatch
            raise ValueError(
                f"the emulator's {name} has shape {shape}, expected {expected}: patterns "
                f"(N, {space.dim}), mean (T,), basis (r, T) and components (N, r)"
            )
        theta, mean, basis, components = (
            np.asarray(arrays[name], dtype=np.float64) for name in EMULATOR_ARRAYS
        )
        n = theta.shape[0]
        if not all(np.isfinite(a).all() for a in (theta, mean, basis, components)):
            raise ValueError("the emulator's arrays must be finite")
        for name, value, least in (("points", points, 2), ("local_points", local_points, 2)):
            if isinstance(value, bool) or int(value) != value or value < least:
                raise ValueError(f"{name} must be an integer >= {least}, received {value!r}")
        width = space.upper - space.lower
        active = np.flatnonzero(width > 0)
        if active.size == 0:
            raise ValueError("the space has no knot of nonzero width: there is nothing to tell")
        if n < active.size + 2:
            raise ValueError(
                f"the emulator needs at least {active.size + 2} patterns, received {n}"
            )
        unit = (theta[:, active] - space.lower[active]) / width[active]
        # Each axis by the responses' slope along it, from a linear fit.
        design = np.column_stack([np.ones(n), unit])
        slopes = np.linalg.lstsq(design, components, rcond=None)[0][1:]
        strength = np.linalg.norm(slopes, axis=1)
        scale = np.maximum(strength / max(float(strength.max()), np.finfo(float).tiny), 0.05)
        spline = RBFInterpolator(unit * scale, components, kernel="thin_plate_spline")
        k = active.size
        dense = qmc.Sobol(k, seed=seed).random(int(points))
        local = qmc.Sobol(k, seed=seed + 1).random(int(local_points))
        emulated = np.concatenate(
            [spline(dense[i : i + _CHUNK] * scale) for i in range(0, dense.shape[0], _CHUNK)]
        )
        return cls(
            partition=partition,
            mean=mean,
            basis=basis,
            active=active,
            scale=scale,
            spline=spline,
            points=dense,
            components=emulated,
            classes=partition.classify(_knots(space, active, dense)),
            local=local,
        )

    @property
    def num_components(self) -> int:
        """r, the principal components the emulator keeps."""
        return int(self.basis.shape[0])

    def emulate(self, patterns: ArrayLike) -> NDArray[np.float64]:
        """The emulated responses ``(M, T)`` of knot values ``(M, K)``."""
        theta = np.atleast_2d(np.asarray(patterns, dtype=np.float64))
        space = self.partition.space
        if theta.shape[1] != space.dim:
            raise ValueError(
                f"patterns must have shape (M, {space.dim}), received shape {list(theta.shape)}"
            )
        width = space.upper - space.lower
        unit = (theta[:, self.active] - space.lower[self.active]) / width[self.active]
        return self.mean + self.spline(unit * self.scale) @ self.basis

    def log_masses(self, records: ArrayLike, noise_std: float | None = None) -> NDArray[np.float64]:
        """``(N, C)`` the log posterior mass of each class, normalised, of records ``(N, T)``.

        Args:
            records: responses as the simulator gives them (the model's sensors, dt, length).
            noise_std: the white noise's std; None: each record's residual against its best
                emulated response, per sample.
        """
        y = np.atleast_2d(np.asarray(records, dtype=np.float64))
        if y.shape[1] != self.mean.shape[0]:
            raise ValueError(
                f"records must have shape (N, {self.mean.shape[0]}), received shape {list(y.shape)}"
            )
        if not np.isfinite(y).all():
            raise ValueError("records must be finite")
        if noise_std is not None and not (math.isfinite(noise_std) and noise_std >= 0):
            raise ValueError(f"noise_std must be finite and >= 0, received {noise_std!r}")
        return np.concatenate(
            [
                self._log_masses(y[i : i + _RECORDS], noise_std)
                for i in range(0, y.shape[0], _RECORDS)
            ]
        )

    def predict(self, records: ArrayLike, noise_std: float | None = None) -> NDArray[np.int64]:
        """``(N,)`` the class of most posterior mass of each record ``(N, T)``."""
        return self.log_masses(records, noise_std).argmax(axis=1)

    def _log_masses(self, y: NDArray[np.float64], noise_std: float | None) -> NDArray[np.float64]:
        centred = y - self.mean
        projected = centred @ self.basis.T
        inside = (projected**2).sum(axis=1)
        outside = np.maximum((centred**2).sum(axis=1) - inside, 0.0)
        squared = (self.components**2).sum(axis=1)
        distance = np.maximum(
            squared[None] - 2.0 * projected @ self.components.T + inside[:, None], 0.0
        )
        samples = y.shape[1]
        floor = 1e-12 * max(float(np.mean(y**2)), np.finfo(float).tiny)
        if noise_std is None:
            variance = np.maximum((distance.min(axis=1) + outside) / samples, floor)
        else:
            variance = np.full(y.shape[0], max(noise_std**2, floor))
        log_weight = -distance / (2.0 * variance[:, None])
        out = self._class_log_masses(log_weight, self.classes)
        weight = np.exp(log_weight - log_weight.max(axis=1, keepdims=True))
        ess = weight.sum(axis=1) ** 2 / (weight**2).sum(axis=1)
        reach = LOCAL_REACH * self.points.shape[0] ** (-1.0 / self.points.shape[1])
        for i in np.flatnonzero(ess < LOCAL_BELOW):
            best = self.points[distance[i].argmin()]
            for half in (reach, reach / 2.0):
                lower = np.maximum(best - half, 0.0)
                upper = np.minimum(best + half, 1.0)
                near = lower + self.local * (upper - lower)
                emulated = self.spline(near * self.scale)
                local = -((emulated - projected[i]) ** 2).sum(axis=1) / (2.0 * variance[i])
                best = near[local.argmax()]
            classes = self.partition.classify(_knots(self.partition.space, self.active, near))
            out[i] = self._class_log_masses(local[None], classes)[0]
        return out

    def _class_log_masses(
        self, log_weight: NDArray[np.float64], classes: NDArray[np.int64]
    ) -> NDArray[np.float64]:
        """``(N, C)`` normalised log masses of weights ``(N, M)`` of points of ``classes``."""
        out = np.full((log_weight.shape[0], self.partition.num_classes), -np.inf)
        for c in np.unique(classes):
            out[:, c] = logsumexp(log_weight[:, classes == c], axis=1)
        return out - logsumexp(out, axis=1, keepdims=True)


def _knots(
    space: PiecewiseLinearSpace, active: NDArray[np.int64], unit: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Knot values ``(M, K)`` of unit coordinates ``(M, k)`` of the active knots."""
    theta = np.tile(space.lower, (unit.shape[0], 1))
    theta[:, active] = space.lower[active] + unit * (space.upper - space.lower)[active]
    return theta
