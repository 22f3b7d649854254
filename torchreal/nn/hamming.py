r"""Hamming-net similarity layer (eqs. 6-8 of Gluck, Dai and Karplus).

The nearest exemplar in Euclidean distance (eq. 6) is the one maximising
:math:`Y^T Q_i - \tfrac12 Q_i^T Q_i` (eq. 7), because :math:`|Y - Q_i|^2 = |Y|^2 - 2(Y^T Q_i -
\tfrac12 |Q_i|^2)` and :math:`|Y|^2` is common to every exemplar. That affine score is one linear
layer with weights :math:`w_{ij} = Q_{ij}` and bias :math:`-\tfrac12 |Q_i|^2` (eq. 8).
"""

import torch
from torch import Tensor, nn

__all__ = ["HammingSimilarity", "class_scores", "hamming_similarity"]


def hamming_similarity(features: Tensor, exemplars: Tensor) -> Tensor:
    r"""Similarity of each feature vector to each exemplar (eq. 8).

    .. math::

        u_i = \sum_{j=1}^{m} w_{ij}\, y_j - \frac12 \sum_{j=1}^{m} w_{ij}^2,
        \qquad w_{ij} = Q_{ij}. \qquad (8)

    Args:
        features: ``(..., m)`` projected feature vectors Y.
        exemplars: ``(n, m)`` exemplars Q, same dtype and device.

    Returns:
        Tensor: ``(..., n)`` similarities u, in squared feature units; ``argmax`` over the last
        dimension is the nearest exemplar.

    Raises:
        ValueError: if the shapes do not agree.

    Example:
        >>> q = torch.tensor([[0.0, 0.0], [2.0, 0.0]])
        >>> hamming_similarity(torch.tensor([[1.5, 0.0]]), q)
        tensor([[0., 1.]])
    """
    if exemplars.dim() != 2:
        raise ValueError(
            f"exemplars must have shape (n, m), received shape {list(exemplars.shape)}"
        )
    if features.dim() < 1 or features.shape[-1] != exemplars.shape[1]:
        raise ValueError(
            f"features must have shape (..., m) with m = {exemplars.shape[1]} as in exemplars, "
            f"received shape {list(features.shape)}"
        )
    bias = -0.5 * (exemplars * exemplars).sum(dim=1)
    flat = features.reshape(-1, features.shape[-1])
    u = torch.addmm(bias, flat, exemplars.T)
    return u.reshape(list(features.shape[:-1]) + [exemplars.shape[0]])


def class_scores(similarity: Tensor, exemplar_labels: Tensor, num_classes: int) -> Tensor:
    r"""Best exemplar similarity of each class: :math:`z_c = \max_{i:\ell_i = c} u_i`.

    Differentiable (the gradient flows to the best exemplar of each class; ties share it as in
    ``torch.amax``). A class with no exemplar scores ``-inf``.

    Args:
        similarity: ``(..., n)`` exemplar similarities u.
        exemplar_labels: ``(n,)`` int64 class of each exemplar, in ``[0, num_classes)``.
        num_classes: C.

    Returns:
        Tensor: ``(..., C)`` class scores.

    Example:
        >>> class_scores(torch.tensor([[1.0, 3.0, 2.0]]), torch.tensor([0, 1, 0]), 2)
        tensor([[2., 3.]])
    """
    if exemplar_labels.dim() != 1 or similarity.dim() < 1:
        raise ValueError(
            f"need similarity (..., n) and exemplar_labels (n,), received shapes "
            f"{list(similarity.shape)} and {list(exemplar_labels.shape)}"
        )
    if similarity.shape[-1] != exemplar_labels.shape[0]:
        raise ValueError(
            f"similarity must have shape (..., n) with n = {exemplar_labels.shape[0]} exemplars, "
            f"received shape {list(similarity.shape)}"
        )
    classes = torch.arange(num_classes, device=exemplar_labels.device)
    member = exemplar_labels.unsqueeze(0) == classes.unsqueeze(1)  # (C, n)
    masked = similarity.unsqueeze(-2).masked_fill(~member, float("-inf"))  # (..., C, n)
    return masked.amax(dim=-1)


class HammingSimilarity(nn.Module):
    """First layer of the classifier: exemplars as weights, similarity u of eq. 8 as output.

    Args:
        exemplars: ``(n, m)`` initial exemplars Q (e.g. from :func:`init_exemplars`); copied
            into an ``nn.Parameter`` so the LVQ optimiser (or autograd) can train them.
        exemplar_labels: ``(n,)`` int64 class of each exemplar; stored as a buffer.
        num_classes: C; ``None`` for ``exemplar_labels.max() + 1``. Every class needs at least
            one exemplar.

    Shape:
        - Input: ``(..., m)`` projected features Y.
        - Output: ``(..., n)`` similarities u; :meth:`class_scores` gives ``(..., C)``.

    Example:
        >>> layer = HammingSimilarity(torch.eye(3), torch.tensor([0, 1, 1]))
        >>> layer(torch.tensor([[0.0, 2.0, 0.0]]))
        tensor([[-0.5000,  1.5000, -0.5000]], grad_fn=<ViewBackward0>)
        >>> layer.class_scores(torch.tensor([[0.0, 2.0, 0.0]]))
        tensor([[-0.5000,  1.5000]], grad_fn=<AmaxBackward0>)
    """

    exemplar_labels: Tensor

    def __init__(
        self, exemplars: Tensor, exemplar_labels: Tensor, num_classes: int | None = None
    ) -> None:
        super().__init__()
        if not isinstance(exemplars, Tensor) or not exemplars.is_floating_point():
            raise TypeError(
                f"exemplars must be a floating-point tensor, received {type(exemplars)}"
            )
        if exemplars.dim() != 2:
            raise ValueError(
                f"exemplars must have shape (n, m), received shape {list(exemplars.shape)}"
            )
        if not isinstance(exemplar_labels, Tensor) or exemplar_labels.dtype != torch.int64:
            raise TypeError("exemplar_labels must be an int64 tensor")
        if exemplar_labels.shape != exemplars.shape[:1]:
            raise ValueError(
                f"exemplar_labels must have shape (n,) = ({exemplars.shape[0]},), "
                f"received shape {list(exemplar_labels.shape)}"
            )
        if exemplars.shape[0] == 0:
            raise ValueError("need at least one exemplar, received n = 0")
        if int(exemplar_labels.min()) < 0:
            raise ValueError(f"exemplar_labels must be >= 0, received {exemplar_labels.tolist()}")
        c = int(exemplar_labels.max()) + 1 if num_classes is None else int(num_classes)
        counts = torch.bincount(exemplar_labels, minlength=c)
        if counts.numel() > c or bool((counts == 0).any()):
            raise ValueError(
                f"every class in [0, {c}) needs at least one exemplar and no label may reach "
                f"num_classes; received exemplars per class {counts.tolist()}"
            )
        self.exemplars = nn.Parameter(exemplars.detach().clone())
        self.register_buffer("exemplar_labels", exemplar_labels.detach().clone())
        self.num_classes = c

    @property
    def num_exemplars(self) -> int:
        """n, the number of exemplars."""
        return self.exemplars.shape[0]

    def forward(self, features: Tensor) -> Tensor:
        """Similarities ``(..., n)`` of ``features`` ``(..., m)`` to every exemplar (eq. 8)."""
        return hamming_similarity(features, self.exemplars)

    def class_scores(self, features: Tensor) -> Tensor:
        """Best-exemplar score of each class, ``(..., m)`` -> ``(..., C)``."""
        return class_scores(
            hamming_similarity(features, self.exemplars), self.exemplar_labels, self.num_classes
        )

    def extra_repr(self) -> str:
        """Options shown in the module's ``repr``."""
        n, m = self.exemplars.shape
        return f"num_exemplars={n}, in_features={m}, num_classes={self.num_classes}"
