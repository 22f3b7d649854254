r"""The knot values read off the projected features: a frozen polynomial layer (issue 16).

The pattern classes are boxes of the knot values, so the best a classifier of the records can
do is to tell where in the space a record's pattern lies. Nearest exemplars in the Fisher space
draw the classes' faces as the bisectors of a few hundred training patterns, and a record near
a face falls on the wrong side of it about as often as the patterns there are sparse. The
:class:`PatternRegression` layer instead reads the knot values themselves off the projected
features Y, a polynomial of degree d in Y standardised, fit by ridge least squares on the
training patterns' noisy copies:

.. math::

    \hat u = W \phi\bigl((Y - \mu) / s\bigr), \qquad
    \phi(z) = (1, z_1, \dots, z_m, z_1^2, z_1 z_2, \dots, z_m^d),

with :math:`\hat u` the knot values in the space's unit coordinates,
:math:`(\theta - \theta^{lo}) / (\theta^{hi} - \theta^{lo})`. The Hamming layer's exemplars
then sit in that space, on the grid of :func:`torchreal.patterns.grid_exemplars`, where
nearest-exemplar classification is the partition's own boxes exactly: the layers stay the
paper's (Fisher projection, Hamming layer, maxnet, LVQ), with this layer between the first two.
"""

import itertools
import math

import torch
from torch import Tensor, nn

__all__ = ["DEFAULT_RIDGE", "FeatureCentring", "PatternRegression"]

DEFAULT_RIDGE = 1e-6
"""The regression's relative ridge. At 1e-3 the cubic's terms shrink enough to cost the suite
of structures up to 2.4 points on clean records (``benchmarks/first_stage.py``,
``results/first_stage.json``)."""

_BLOCK_VALUES = 1 << 23  # monomial factors expanded at once in a fit (64 MiB of float64)


class FeatureCentring(nn.Module):
    """The features less their training mean, ahead of the projection that a regression reads.

    The log-power features sit far from zero (about -9 for a record of 1e-3 rad/s^2), and a
    Fisher direction that tells the patterns apart by a thousandth of that is rounded in float32
    to about its own width; the regression, which standardises each direction, would carry that
    rounding into the knot values (1.5e-3 of the range on the station, 5e-5 centred). The
    projection is shift-invariant in its fit, so centring changes only the rounding.

    Shape:
        - Input: ``(..., d)`` features.
        - Output: ``(..., d)``, the same less ``mean``.

    Args:
        mean: ``(d,)`` the training features' mean.
    """

    mean: Tensor

    def __init__(self, mean: Tensor) -> None:
        super().__init__()
        if mean.dim() != 1:
            raise ValueError(f"mean must have shape (d,), received shape {list(mean.shape)}")
        self.register_buffer("mean", mean.detach().clone())

    def forward(self, features: Tensor) -> Tensor:
        """``features`` ``(..., d)`` less the training mean."""
        return features - self.mean


def _terms(inputs: int, degree: int) -> Tensor:
    """(P, d) indices into ``(1, z_1, ..., z_m)`` whose products are the monomials."""
    rows = itertools.combinations_with_replacement(range(inputs + 1), degree)
    return torch.tensor(list(rows), dtype=torch.int64).reshape(-1, degree)


class PatternRegression(nn.Module):
    r"""The knot values, in unit coordinates, as a polynomial of the projected features.

    Frozen (buffers only): fit once with :meth:`fit`, like the Fisher projection. Exported
    with the rest of the classifier (an index gather, a product and one matrix product).

    Shape:
        - Input: ``(..., m)`` projected features Y.
        - Output: ``(..., K)`` knot values in unit coordinates (0 and 1 at the space's bounds;
          a record outside the training patterns may read beyond them).

    Args:
        in_features: m.
        out_features: K, the knots.
        degree: d >= 1, the polynomial's degree.
    """

    terms: Tensor
    mean: Tensor
    scale: Tensor
    weight: Tensor

    def __init__(self, in_features: int = 1, out_features: int = 1, degree: int = 3) -> None:
        super().__init__()
        for name, value in (("in_features", in_features), ("out_features", out_features)):
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, received {value!r}")
        if isinstance(degree, bool) or int(degree) != degree or degree < 1:
            raise ValueError(f"degree must be an integer >= 1, received {degree!r}")
        terms = _terms(int(in_features), int(degree))
        self.register_buffer("terms", terms)
        self.register_buffer("mean", torch.zeros(int(in_features)))
        self.register_buffer("scale", torch.ones(int(in_features)))
        self.register_buffer("weight", torch.zeros(int(out_features), terms.shape[0]))

    @property
    def in_features(self) -> int:
        """m, the projected features read."""
        return int(self.mean.shape[0])

    @property
    def out_features(self) -> int:
        """K, the knot values given."""
        return int(self.weight.shape[0])

    @property
    def degree(self) -> int:
        """d, the polynomial's degree."""
        return int(self.terms.shape[1])

    def expand(self, projected: Tensor) -> Tensor:
        """The monomials ``(..., P)`` of ``projected`` ``(..., m)`` standardised."""
        if projected.dim() < 1 or projected.shape[-1] != self.mean.shape[0]:
            raise ValueError(
                f"projected features must have shape (..., {self.mean.shape[0]}), received "
                f"shape {list(projected.shape)}"
            )
        z = (projected - self.mean) / self.scale
        ones = torch.ones_like(z[..., :1])
        picked = torch.cat([ones, z], dim=-1).index_select(-1, self.terms.flatten())
        shape = list(z.shape[:-1]) + [self.terms.shape[0], self.terms.shape[1]]
        return picked.reshape(shape).prod(dim=-1)

    def fit(
        self, projected: Tensor, targets: Tensor, ridge: float = DEFAULT_RIDGE
    ) -> "PatternRegression":
        r"""Fit the weights by ridge least squares; the buffers take the data's dtype.

        The ridge is relative: :math:`(A^T A + \lambda\, \mathrm{tr}(A^T A)/P\, I) W^T = A^T U`
        with A the monomials of the N samples, so ``ridge`` does not depend on their scale.

        Args:
            projected: ``(N, m)`` projected features of the training samples.
            targets: ``(N, K)`` their knot values in unit coordinates.
            ridge: :math:`\lambda >= 0`.

        Returns:
            PatternRegression: ``self``, fitted.

        Raises:
            ValueError: shapes that do not match the layer, fewer samples than monomials
                without a ridge, a negative ``ridge`` or non-finite data.
        """
        if projected.dim() != 2 or projected.shape[1] != self.in_features:
            raise ValueError(
                f"projected must have shape (N, {self.in_features}), received shape "
                f"{list(projected.shape)}"
            )
        if targets.shape != (projected.shape[0], self.out_features):
            raise ValueError(
                f"targets must have shape ({projected.shape[0]}, {self.out_features}), "
                f"received shape {list(targets.shape)}"
            )
        if not (math.isfinite(ridge) and ridge >= 0.0):
            raise ValueError(f"ridge must be finite and >= 0, received {ridge!r}")
        if ridge == 0.0 and projected.shape[0] < self.terms.shape[0]:
            raise ValueError(
                f"a degree-{self.degree} regression on {self.in_features} features has "
                f"{self.terms.shape[0]} terms: without a ridge it needs at least as many "
                f"samples, received {projected.shape[0]}"
            )
        if not (bool(torch.isfinite(projected).all()) and bool(torch.isfinite(targets).all())):
            raise ValueError("projected features and targets must be finite")
        dtype = projected.dtype
        data = projected.double()
        self.mean = data.mean(dim=0)
        spread = data.std(dim=0, correction=0)
        self.scale = torch.where(spread > 0, spread, torch.ones_like(spread))
        self.terms = self.terms.to(projected.device)
        # The normal equations summed over blocks of rows: the monomials of a large training
        # set (P of them per sample) need not be held at once.
        terms = self.terms.shape[0]
        rows = max(1, _BLOCK_VALUES // (terms * self.degree))
        gram = data.new_zeros(terms, terms)
        moments = data.new_zeros(terms, self.out_features)
        goals = targets.double()
        for start in range(0, data.shape[0], rows):
            a = self.expand(data[start : start + rows])
            gram += a.T @ a
            moments += a.T @ goals[start : start + rows]
        gram += (
            ridge
            * gram.diagonal().mean()
            * torch.eye(gram.shape[0], dtype=gram.dtype, device=gram.device)
        )
        self.weight = torch.linalg.solve(gram, moments).T.contiguous()
        self.mean, self.scale, self.weight = (
            self.mean.to(dtype),
            self.scale.to(dtype),
            self.weight.to(dtype),
        )
        return self

    def forward(self, projected: Tensor) -> Tensor:
        """Knot values ``(..., K)`` in unit coordinates of ``projected`` ``(..., m)``."""
        return self.expand(projected) @ self.weight.T

    def extra_repr(self) -> str:
        """Options shown in the module's ``repr``."""
        return (
            f"in_features={self.in_features}, out_features={self.out_features}, "
            f"degree={self.degree}"
        )
