"""The piecewise-linear parameter space of an unknown odd function (the paper's Fig. 1b, Fig. 7).

It lives with the simulator, the lowest layer, because a structure defines its unknown's
admissible values; :mod:`torchreal.patterns` designates classes over it and re-exports it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["PiecewiseLinearSpace", "piecewise_linear"]

Bound = Callable[[NDArray[np.float64]], ArrayLike]


def piecewise_linear(knots: ArrayLike, values: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
    r"""Evaluate odd piecewise-linear functions through the origin and their knot values.

    .. math::
        f(x) = \operatorname{sign}(x)\, \hat f(|x|), \qquad
        \hat f \text{ linear between } (0, 0), (x_1, \theta_1), \ldots, (x_K, \theta_K),
        \quad \hat f(x) = \theta_K \text{ for } x > x_K.

    The flat extension past the last knot keeps a curve that falls on its last segment from
    turning negative at higher rates (negative damping there would feed energy in).

    Args:
        knots: (K,) positive, strictly increasing abscissae :math:`x_1 < \dots < x_K`.
        values: (..., K) function values at the knots.
        x: (M,) points to evaluate at, of either sign.

    Returns:
        (..., M) float64 array of :math:`f(x)`.
    """
    knots = np.asarray(knots, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    if values.shape[-1:] != knots.shape:
        raise ValueError(
            f"values must end in the number of knots {knots.shape[0]}, got shape {values.shape}"
        )
    grid = np.concatenate([[0.0], knots])
    magnitude = np.abs(x)
    # Segment index j such that grid[j] <= |x| < grid[j+1]; clipped to the last knot.
    j = np.clip(np.searchsorted(grid, magnitude, side="right") - 1, 0, knots.shape[0] - 1)
    full = np.concatenate([np.zeros(values.shape[:-1] + (1,)), values], axis=-1)
    left, right = full[..., j], full[..., j + 1]
    weight = np.clip((magnitude - grid[j]) / (grid[j + 1] - grid[j]), 0.0, 1.0)
    return np.sign(x) * (left + weight * (right - left))


class PiecewiseLinearSpace:
    """The box of admissible knot values: every point is a candidate model of f.

    An unknown of several curves (a joint's damping and its stiffness, each through its own
    knots) is one space whose vector is the curves' knot values end to end: ``sizes`` says how
    many knots each curve holds, ``knots`` is their abscissae in the same order (increasing
    within each curve), and :meth:`split`, :meth:`part` and :meth:`resample` work curve by
    curve. Everything that sees only the box (the dichotomy, the classifier) is the same.

    Args:
        knots: (K,) positive knot abscissae, strictly increasing within each curve (for a
            damping torque, gimbal rates in rad/s).
        lower: (K,) lower bound of f at the knots (for a damping torque, N m).
        upper: (K,) upper bound of f at the knots, ``upper >= lower``.
        sizes: the knots of each curve, in order, summing to K; default one curve of K.

    Example:
        >>> space = PiecewiseLinearSpace([1.0, 2.0], [0.0, 0.0], [1.0, 4.0])
        >>> space.sample(3, np.random.default_rng(0)).shape
        (3, 2)
        >>> space.curve(np.array([1.0, 3.0]), np.array([-0.5, 1.5, 9.0])).tolist()
        [-0.5, 2.0, 3.0]
    """

    def __init__(
        self,
        knots: ArrayLike,
        lower: ArrayLike,
        upper: ArrayLike,
        *,
        sizes: Sequence[int] | None = None,
    ) -> None:
        knots = np.asarray(knots, dtype=np.float64)
        lower = np.asarray(lower, dtype=np.float64)
        upper = np.asarray(upper, dtype=np.float64)
        if knots.ndim != 1 or knots.size == 0:
            raise ValueError(f"knots must be a non-empty 1-D array, got shape {knots.shape}")
        if sizes is None:
            sizes = (knots.size,)
        if (
            not isinstance(sizes, Sequence)
            or not sizes
            or not all(isinstance(n, int | np.integer) and n >= 1 for n in sizes)
            or sum(sizes) != knots.size
        ):
            raise ValueError(
                f"sizes must be positive knot counts summing to {knots.size}, received {sizes!r}"
            )
        self.sizes: tuple[int, ...] = tuple(int(n) for n in sizes)
        for part in self.segments:
            curve = knots[part]
            if not np.all(np.isfinite(curve)) or curve[0] <= 0 or np.any(np.diff(curve) <= 0):
                which = "" if len(self.sizes) == 1 else f" of each curve (sizes {self.sizes})"
                raise ValueError(
                    f"knots{which} must be positive and strictly increasing, got {knots}"
                )
        for name, bound in (("lower", lower), ("upper", upper)):
            if bound.shape != knots.shape:
                raise ValueError(f"{name} must have shape {knots.shape}, got {bound.shape}")
            if np.any(np.isnan(bound)):
                raise ValueError(f"{name} must not hold NaN, got {bound}")
        if np.any(upper < lower):
            raise ValueError(f"upper must be >= lower at every knot, got {lower=} and {upper=}")
        self.knots, self.lower, self.upper = knots, lower, upper
        for array in (self.knots, self.lower, self.upper):
            array.setflags(write=False)

    @property
    def segments(self) -> tuple[slice, ...]:
        """Where each curve's knot values sit in a pattern, one slice per curve."""
        ends = np.cumsum((0, *self.sizes))
        return tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True))

    @property
    def num_curves(self) -> int:
        """The curves the unknown holds, C (1 for one curve)."""
        return len(self.sizes)

    def split(self, theta: ArrayLike) -> list[NDArray[np.float64]]:
        """Patterns (..., K) as the values of each curve, C arrays (..., K_c)."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape[-1:] != self.knots.shape:
            raise ValueError(f"theta must end in {self.dim} knot values, got shape {theta.shape}")
        return [theta[..., part] for part in self.segments]

    def part(self, index: int) -> PiecewiseLinearSpace:
        """Curve ``index``'s own space, one curve over its knots and bounds."""
        if not 0 <= index < self.num_curves:
            raise ValueError(f"curve must be in [0, {self.num_curves}), received {index!r}")
        part = self.segments[index]
        return PiecewiseLinearSpace(self.knots[part], self.lower[part], self.upper[part])

    def resample(self, theta: ArrayLike, other: PiecewiseLinearSpace) -> NDArray[np.float64]:
        """Patterns (..., K) of this space as their values on ``other``'s knots, (..., K').

        Each curve is read, piecewise-linearly, at the knots of the same curve of ``other``,
        which must hold as many curves.
        """
        if other.num_curves != self.num_curves:
            raise ValueError(
                f"cannot resample {self.num_curves} curves onto a space of {other.num_curves}"
            )
        parts = [
            piecewise_linear(self.knots[mine], values, other.knots[theirs])
            for mine, theirs, values in zip(
                self.segments, other.segments, self.split(theta), strict=True
            )
        ]
        return np.concatenate(parts, axis=-1)

    @classmethod
    def from_bounds(cls, knots: ArrayLike, lower: Bound, upper: Bound) -> PiecewiseLinearSpace:
        """Build the space from bound curves ``lower(x)``, ``upper(x)`` evaluated at the knots."""
        knots = np.asarray(knots, dtype=np.float64)
        return cls(knots, np.asarray(lower(knots), float), np.asarray(upper(knots), float))

    @property
    def dim(self) -> int:
        """The number of knots K, the dimension of the space."""
        return int(self.knots.shape[0])

    def sample(self, n: int, rng: np.random.Generator | int | None = None) -> NDArray[np.float64]:
        """Draw ``n`` patterns uniformly from the box, (n, K)."""
        if not np.all(np.isfinite(self.upper - self.lower)):
            raise ValueError("cannot sample uniformly from an unbounded space")
        rng = np.random.default_rng(rng)
        return self.lower + rng.random((int(n), self.dim)) * (self.upper - self.lower)

    def curve(
        self, theta: ArrayLike, x: ArrayLike, *, index: int | None = None
    ) -> NDArray[np.float64]:
        """Evaluate the odd piecewise-linear curves of patterns ``theta`` (..., K) at ``x`` (M,).

        Args:
            theta: (..., K) patterns.
            x: (M,) abscissae.
            index: which curve, for a space of several (required there).
        """
        if index is None:
            if self.num_curves > 1:
                raise ValueError(f"the space holds {self.num_curves} curves; say which with index=")
            index = 0
        if not 0 <= index < self.num_curves:
            raise ValueError(f"index must be in [0, {self.num_curves}), received {index!r}")
        part = self.segments[index]
        return piecewise_linear(self.knots[part], self.split(theta)[index], x)

    def contains(self, theta: ArrayLike, *, rtol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether each pattern (..., K) lies in the box, to a relative tolerance ``rtol``."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape[-1:] != self.knots.shape:
            raise ValueError(f"theta must end in {self.dim} knot values, got shape {theta.shape}")
        slack = rtol * np.maximum(np.abs(self.lower), np.abs(self.upper))
        inside = (theta >= self.lower - slack) & (theta <= self.upper + slack)
        return np.all(inside, axis=-1)

    def __repr__(self) -> str:
        sizes = "" if self.num_curves == 1 else f", sizes={self.sizes}"
        return (
            f"PiecewiseLinearSpace(knots={self.knots}, lower={self.lower}, "
            f"upper={self.upper}{sizes})"
        )
