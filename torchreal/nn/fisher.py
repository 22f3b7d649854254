r"""Fisher's discriminant projection (eqs. 1-5 of Gluck, Dai and Karplus).

The feature extractor is the linear map whose rows are the leading eigenvectors of
:math:`S_w^{-1} S_b`. It is fitted once, in closed form, and then frozen: a bias-free linear layer
whose weight lives in the ``state_dict`` as a buffer and takes no gradient.
"""

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from torchreal._checks import _check_finite, _check_floating

__all__ = ["FisherProjection", "fisher_directions", "scatter_matrices"]


def _check_labels(features: Tensor, labels: Tensor, num_classes: int | None) -> int:
    _check_floating(features, "features")
    if features.dim() != 2:
        raise ValueError(f"features must have shape (N, d), received shape {list(features.shape)}")
    if labels.dtype != torch.int64:
        raise TypeError(f"labels must be an int64 tensor, received dtype {labels.dtype}")
    if labels.shape != features.shape[:1]:
        raise ValueError(
            f"labels must have shape (N,) = ({features.shape[0]},) to match features, "
            f"received shape {list(labels.shape)}"
        )
    if labels.numel() == 0:
        raise ValueError("features must hold at least one sample, received N = 0")
    if int(labels.min()) < 0:
        raise ValueError(f"labels must be >= 0, received minimum {int(labels.min())}")
    c = int(labels.max()) + 1 if num_classes is None else num_classes
    if int(labels.max()) >= c:
        raise ValueError(
            f"labels must be < num_classes = {c}, received maximum {int(labels.max())}"
        )
    counts = torch.bincount(labels, minlength=c)
    if bool((counts == 0).any()):
        empty = torch.nonzero(counts == 0).flatten().tolist()
        raise ValueError(f"every class needs at least one sample; classes {empty} have none")
    _check_finite(features, "features")
    return c


def scatter_matrices(
    features: Tensor, labels: Tensor, num_classes: int | None = None
) -> tuple[Tensor, Tensor]:
    r"""Within- and between-class scatter matrices (eqs. 1-4).

    .. math::

        S_w = \frac{1}{N} \sum_{i=1}^{C} \sum_{j=1}^{N_i} (X_{ij} - M_i)(X_{ij} - M_i)^T, \qquad (1)

        S_b = \sum_{i=1}^{C} \frac{N_i}{N} (M_i - M_0)(M_i - M_0)^T, \qquad (2)

    with class means :math:`M_i = \frac{1}{N_i}\sum_j X_{ij}` (3) and overall mean
    :math:`M_0 = \frac{1}{N}\sum_{i,j} X_{ij}` (4). The OCR of eqs. 1-2 is garbled; the
    :math:`1/N` and :math:`N_i/N` weights chosen here make :math:`S_w + S_b` the total (biased)
    covariance, which is also scikit-learn's convention, so the directions are comparable.
    The sums are formed in float64 whatever the input dtype.

    Args:
        features: ``(N, d)`` samples X.
        labels: ``(N,)`` int64 class indices in ``[0, num_classes)``.
        num_classes: C; ``None`` for ``labels.max() + 1``. Every class needs a sample.

    Returns:
        tuple[Tensor, Tensor]: ``(S_w, S_b)``, each ``(d, d)`` float64 on ``features.device``.

    Example:
        >>> x = torch.tensor([[0.0], [2.0], [10.0], [12.0]])
        >>> sw, sb = scatter_matrices(x, torch.tensor([0, 0, 1, 1]))
        >>> sw.item(), sb.item()
        (1.0, 25.0)
    """
    c = _check_labels(features, labels, num_classes)
    x = features.to(torch.float64)
    n = x.shape[0]
    counts = torch.bincount(labels, minlength=c).to(torch.float64)
    means = torch.zeros(c, x.shape[1], dtype=torch.float64, device=x.device)
    means.index_add_(0, labels, x)
    means = means / counts[:, None]
    centred = x - means[labels]
    within = centred.T @ centred / n
    offsets = means - x.mean(dim=0)
    between = (offsets * (counts / n)[:, None]).T @ offsets
    return within, between


def fisher_directions(
    features: Tensor,
    labels: Tensor,
    num_components: int | None = None,
    shrinkage: float = 0.0,
    num_classes: int | None = None,
) -> tuple[Tensor, Tensor]:
    r"""Leading solutions of :math:`S_b v = \lambda S_w v`: the paper's transformation matrix A.

    The generalised symmetric eigenproblem is solved by whitening, which never forms
    :math:`S_w^{-1} S_b` (not symmetric, and ill-conditioned to invert): with
    :math:`S_w = U \operatorname{diag}(\sigma) U^T` and
    :math:`W = U \operatorname{diag}(\sigma)^{-1/2}`,
    the symmetric matrix :math:`W^T S_b W` has the same eigenvalues and eigenvectors :math:`z`
    with :math:`v = W z`. Shrinkage regularises the within-class scatter,

    .. math::

        S_w \leftarrow (1 - \alpha)\, S_w + \alpha\, \frac{\operatorname{tr} S_w}{d}\, I,

    and ``shrinkage=0.0`` (:math:`\alpha = 0`) is the paper's plain form. A singular (or
    numerically singular: smallest eigenvalue below ``d * eps64 * largest``) :math:`S_w`
    raises ``ValueError`` asking for ``shrinkage > 0`` — with fewer than ``d + C`` samples it is
    always singular.

    Step 2 of the paper normalises the eigenvectors: each row of the result has unit Euclidean
    norm (as in scikit-learn's eigen solver), its largest-magnitude entry made positive so the
    sign is deterministic. Rows are sorted by eigenvalue, largest first (step 2); only the first
    :math:`C - 1` eigenvalues can be non-zero, since :math:`\operatorname{rank} S_b \le C - 1`.

    The projection is applied to X directly, not to :math:`X - M_0` (eq. 5): centring would only
    translate every feature vector, and nearest-exemplar classification is translation
    invariant once the exemplars are fitted in the same space.

    Args:
        features: ``(N, d)`` training samples.
        labels: ``(N,)`` int64 class indices.
        num_components: m, rows of A; ``None`` for ``min(C - 1, d)`` (at least 1).
        shrinkage: :math:`\alpha \in [0, 1]`.
        num_classes: C; ``None`` for ``labels.max() + 1``.

    Returns:
        tuple[Tensor, Tensor]: ``directions`` ``(m, d)`` (rows :math:`v_k^T`) and
        ``eigenvalues`` ``(m,)`` (dimensionless ratios of between- to within-class variance along
        each direction, descending), both in the dtype and on the device of ``features``.

    Raises:
        ValueError: on bad shapes, labels, ``num_components``, ``shrinkage``, or a singular
            within-class scatter.
        TypeError: on a non-floating ``features`` or non-int64 ``labels``.
    """
    if not 0.0 <= shrinkage <= 1.0:
        raise ValueError(f"shrinkage must lie in [0, 1], received {shrinkage}")
    within, between = scatter_matrices(features, labels, num_classes)
    d = within.shape[0]
    c = int(labels.max()) + 1 if num_classes is None else num_classes
    m = max(min(c - 1, d), 1) if num_components is None else num_components
    if not 1 <= m <= d:
        raise ValueError(f"num_components must lie in [1, d = {d}], received {num_components}")
    if shrinkage > 0.0:
        scale = torch.trace(within) / d
        eye = torch.eye(d, dtype=within.dtype, device=within.device)
        within = (1.0 - shrinkage) * within + shrinkage * scale * eye
    sigma, u = torch.linalg.eigh(within)
    largest = float(sigma[-1])
    tol = d * torch.finfo(torch.float64).eps * max(largest, 0.0)
    if not largest > 0.0 or float(sigma[0]) <= tol:
        raise ValueError(
            f"the within-class scatter S_w ({d} x {d}) is singular (eigenvalues from "
            f"{float(sigma[0]):.3e} to {largest:.3e}); pass shrinkage > 0 (received {shrinkage}) "
            f"or use more samples (received N = {features.shape[0]}) or fewer features"
        )
    whitening = u / sigma.sqrt()
    lam, z = torch.linalg.eigh(whitening.T @ between @ whitening)
    lam, z = lam.flip(0)[:m], z.flip(1)[:, :m]
    v = whitening @ z  # (d, m), S_w-orthonormal columns
    v = v / torch.linalg.vector_norm(v, dim=0)
    pivot = v.abs().argmax(dim=0)
    v = v * torch.sign(v.gather(0, pivot[None, :]))
    return v.T.to(features.dtype).contiguous(), lam.clamp_min(0.0).to(features.dtype)


class FisherProjection(nn.Module):
    r"""Frozen Fisher projection :math:`Y = A X` (eq. 5): a bias-free linear map with no gradients.

    ``weight`` ``(m, d)`` and ``eigenvalues`` ``(m,)`` are buffers, so they are saved in the
    ``state_dict``, follow ``.to()``, are exported as constants and never reach an optimiser.
    Construct with the shapes to load a saved ``state_dict``, or with none and call :meth:`fit`.

    Args:
        in_features: d; ``None`` for an empty, unfitted projection.
        num_components: m; ``None`` for an empty, unfitted projection.
        device: device of the buffers.
        dtype: dtype of the buffers.

    Shape:
        - Input: ``(..., d)``.
        - Output: ``(..., m)``.

    Example:
        >>> x = torch.randn(60, 5) + torch.arange(3).repeat_interleave(20)[:, None]
        >>> proj = FisherProjection().fit(x, torch.arange(3).repeat_interleave(20))
        >>> proj.weight.shape, proj(x).shape, proj.weight.requires_grad
        (torch.Size([2, 5]), torch.Size([60, 2]), False)
    """

    weight: Tensor
    eigenvalues: Tensor

    def __init__(
        self,
        in_features: int | None = None,
        num_components: int | None = None,
        *,
        device: torch.device | None = None,
        dtype: torch.dtype | None = None,
    ) -> None:
        super().__init__()
        d = 0 if in_features is None else in_features
        m = 0 if num_components is None else num_components
        if d < 0 or m < 0 or m > d:
            raise ValueError(
                f"need 0 <= num_components <= in_features, received in_features={in_features}, "
                f"num_components={num_components}"
            )
        self.register_buffer("weight", torch.zeros(m, d, device=device, dtype=dtype))
        self.register_buffer("eigenvalues", torch.zeros(m, device=device, dtype=dtype))

    @property
    def in_features(self) -> int:
        """d, the input dimension."""
        return self.weight.shape[1]

    @property
    def num_components(self) -> int:
        """m, the output dimension."""
        return self.weight.shape[0]

    def fit(
        self,
        features: Tensor,
        labels: Tensor,
        num_components: int | None = None,
        shrinkage: float = 0.0,
        num_classes: int | None = None,
    ) -> "FisherProjection":
        """Fit the directions with :func:`fisher_directions`; the buffers take the data's dtype.

        Args:
            features: ``(N, d)`` training samples.
            labels: ``(N,)`` int64 class indices.
            num_components: m; ``None`` for ``min(C - 1, d)``.
            shrinkage: within-class scatter shrinkage in ``[0, 1]``; 0 is the paper's form.
            num_classes: C; ``None`` for ``labels.max() + 1``.

        Returns:
            FisherProjection: ``self``, fitted.
        """
        directions, eigenvalues = fisher_directions(
            features, labels, num_components, shrinkage, num_classes
        )
        self.weight = directions
        self.eigenvalues = eigenvalues
        return self

    def forward(self, features: Tensor) -> Tensor:
        """Project ``features`` ``(..., d)`` to ``(..., m)``."""
        if features.dim() < 1 or features.shape[-1] != self.weight.shape[1]:
            raise ValueError(
                f"features must have shape (..., {self.weight.shape[1]}), "
                f"received shape {list(features.shape)}"
            )
        return F.linear(features, self.weight)

    def extra_repr(self) -> str:
        """Options shown in the module's ``repr``."""
        return f"in_features={self.in_features}, num_components={self.num_components}"
