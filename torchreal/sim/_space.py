"""The piecewise-linear parameter space of an unknown odd function (the paper's Fig. 1b, Fig. 7).

It lives with the simulator, the lowest layer, because a structure defines its unknown's
admissible values; :mod:`torchreal.patterns` designates classes over it and re-exports it.
"""

from __future__ import annotations

from collections.abc import Callable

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

    Args:
        knots: (K,) positive, strictly increasing knot abscissae (for a damping torque, gimbal
            rates in rad/s).
        lower: (K,) lower bound of f at the knots (for a damping torque, N m).
        upper: (K,) upper bound of f at the knots, ``upper >= lower``.

    Example:
        >>> space = PiecewiseLinearSpace([1.0, 2.0], [0.0, 0.0], [1.0, 4.0])
        >>> space.sample(3, np.random.default_rng(0)).shape
        (3, 2)
        >>> space.curve(np.array([1.0, 3.0]), np.array([-0.5, 1.5, 9.0])).tolist()
        [-0.5, 2.0, 3.0]
    """

    def __init__(self, knots: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> None:
        knots = np.asarray(knots, dtype=np.float64)
        lower = np.asarray(lower, dtype=np.float64)
        upper = np.asarray(upper, dtype=np.float64)
        if knots.ndim != 1 or knots.size == 0:
            raise ValueError(f"knots must be a non-empty 1-D array, got shape {knots.shape}")
        if not np.all(np.isfinite(knots)) or knots[0] <= 0 or np.any(np.diff(knots) <= 0):
            raise ValueError(f"knots must be positive and strictly increasing, got {knots}")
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

    def curve(self, theta: ArrayLike, x: ArrayLike) -> NDArray[np.float64]:
        """Evaluate the odd piecewise-linear curves of patterns ``theta`` (..., K) at ``x`` (M,)."""
        return piecewise_linear(self.knots, theta, x)

    def contains(self, theta: ArrayLike, *, rtol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether each pattern (..., K) lies in the box, to a relative tolerance ``rtol``."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape[-1:] != self.knots.shape:
            raise ValueError(f"theta must end in {self.dim} knot values, got shape {theta.shape}")
        slack = rtol * np.maximum(np.abs(self.lower), np.abs(self.upper))
        inside = (theta >= self.lower - slack) & (theta <= self.upper + slack)
        return np.all(inside, axis=-1)

    def __repr__(self) -> str:
        return f"PiecewiseLinearSpace(knots={self.knots}, lower={self.lower}, upper={self.upper})"
