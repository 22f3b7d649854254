r"""The paper's modified learning vector quantisation (eqs. 12-14) as a ``torch.optim.Optimizer``.

For a training feature vector Y of class c, with winner :math:`Q_s` (the nearest exemplar,
eq. 6) and :math:`Q_{c'}` the nearest exemplar of class c:

1. correct classification (:math:`\ell_s = c`), only during the first ``attract_epochs``
   epochs:

   .. math:: Q_s(t+1) = Q_s(t) + \eta\,[Y - Q_s(t)] \qquad (12)

2. misclassification (:math:`\ell_s \ne c`), in every epoch: punish the winner and reward the
   nearest exemplar of the right class,

   .. math::

       Q_s(t+1) = Q_s(t) - \eta\,[Y - Q_s(t)], \qquad (13)

       Q_{c'}(t+1) = Q_{c'}(t) + \eta\,[Y - Q_{c'}(t)]. \qquad (14)

The OCR of eqs. 12-14 is partly garbled; signs follow the text ("punish", "reward") and
Kohonen's LVQ. The rate :math:`0 < \eta < 1` is ``param_groups[0]["lr"]`` read at every step, so
any ``torch.optim.lr_scheduler`` drives its decay to zero, on which convergence rests.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import torch
from torch import Tensor
from torch.optim import Optimizer

__all__ = ["LVQ"]

_MODES = ("sequential", "vectorized")


class LVQ(Optimizer):
    r"""Modified LVQ (eqs. 12-14) over one exemplar tensor ``(n, m)``.

    Call :meth:`step` with a batch of features and targets, and :meth:`end_epoch` after each pass
    over the training set (the attraction of eq. 12 stops after ``attract_epochs`` of them).
    Nearness is squared Euclidean distance (eq. 6); ties go to the lowest exemplar index.

    Batch semantics (``mode``):

    - ``"sequential"``: the samples are taken one at a time, in order, each seeing the exemplars
      as updated by the previous ones. This is the paper's online rule, and equal bit for bit to
      the plain loop: for each sample, ``d = ((Q - y) ** 2).sum(1)``, ``s = argmin d`` and the
      updates ``Q[j] = Q[j] + lr * (y - Q[j])`` (``-`` for eq. 13) applied in the order 13, 14.
    - ``"vectorized"``: every sample is classified against the exemplars as they were at the start
      of the step (distances from one matrix product), and each exemplar then moves by ``lr``
      times the *mean* of the signed differences :math:`\pm(Y_i - Q_j)` of the samples that move
      it (as rewarded or punished winner, or as rewarded nearest exemplar of the right class; a
      correct sample after the attraction epochs moves nothing and is not counted):

      .. math::

          Q_j \leftarrow Q_j + \frac{\eta}{|I_j|} \sum_{i \in I_j} \sigma_i\,(Y_i - Q_j),
          \qquad \sigma_i = \pm 1.

      The mean (not the sum) keeps the step size independent of the batch size; with one sample
      per batch it is the sequential rule (up to rounding of the expanded distance, which can
      only change the choice between two exemplars at the same distance to within rounding).

    Args:
        params: an iterable holding exactly one tensor, the exemplars ``(n, m)`` (e.g.
            ``HammingSimilarity.exemplars``), floating point.
        exemplar_labels: ``(n,)`` int64 class of each exemplar.
        lr: initial learning rate :math:`\eta \in (0, 1)`.
        attract_epochs: number of initial epochs during which eq. 12 applies.
        mode: ``"sequential"`` or ``"vectorized"``.

    Example:
        >>> q = torch.nn.Parameter(torch.tensor([[0.0], [1.0]]))
        >>> opt = LVQ([q], torch.tensor([0, 1]), lr=0.5, attract_epochs=1)
        >>> opt.step(torch.tensor([[0.4]]), torch.tensor([1]))  # misclassified by exemplar 0
        tensor(1)
        >>> q.data.flatten().tolist()  # 0 pushed away from 0.4, 1 pulled towards it
        [-0.20000000298023224, 0.699999988079071]
    """

    def __init__(
        self,
        params: Iterable[Tensor] | Iterable[dict[str, Any]],
        exemplar_labels: Tensor,
        lr: float = 0.05,
        attract_epochs: int = 5,
        mode: str = "sequential",
    ) -> None:
        if not 0.0 <= lr < 1.0:
            raise ValueError(f"lr must lie in [0, 1), received {lr}")
        if attract_epochs < 0:
            raise ValueError(f"attract_epochs must be >= 0, received {attract_epochs}")
        if mode not in _MODES:
            raise ValueError(f"mode must be one of {_MODES}, received {mode!r}")
        defaults = {"lr": lr, "attract_epochs": attract_epochs, "mode": mode}
        super().__init__(params, defaults)
        tensors = [p for group in self.param_groups for p in group["params"]]
        if len(tensors) != 1:
            raise ValueError(
                f"LVQ trains exactly one exemplar tensor, received {len(tensors)} tensors"
            )
        (exemplars,) = tensors
        if exemplars.dim() != 2 or not exemplars.is_floating_point():
            raise ValueError(
                f"the exemplars must be a floating-point tensor of shape (n, m), received shape "
                f"{list(exemplars.shape)} and dtype {exemplars.dtype}"
            )
        if not isinstance(exemplar_labels, Tensor) or exemplar_labels.dtype != torch.int64:
            raise TypeError("exemplar_labels must be an int64 tensor")
        if exemplar_labels.shape != exemplars.shape[:1]:
            raise ValueError(
                f"exemplar_labels must have shape (n,) = ({exemplars.shape[0]},), received shape "
                f"{list(exemplar_labels.shape)}"
            )
        if exemplar_labels.numel() == 0 or int(exemplar_labels.min()) < 0:
            raise ValueError("exemplar_labels must be non-empty and >= 0")
        self.exemplar_labels = exemplar_labels.detach().to(exemplars.device)
        self._has_exemplar = torch.bincount(self.exemplar_labels) > 0
        self._labels_list: list[int] = self.exemplar_labels.tolist()
        self.state[exemplars]["epoch"] = 0

    @property
    def exemplars(self) -> Tensor:
        """The trained exemplar tensor ``(n, m)``."""
        return self.param_groups[0]["params"][0]

    @property
    def epoch(self) -> int:
        """Number of completed epochs (calls of :meth:`end_epoch`)."""
        return int(self.state[self.exemplars].get("epoch", 0))

    def end_epoch(self) -> None:
        """Mark the end of a pass over the training set."""
        self.state[self.exemplars]["epoch"] = self.epoch + 1

    def _check_batch(self, features: Tensor, targets: Tensor) -> None:
        q = self.exemplars
        if features.dim() != 2 or features.shape[1] != q.shape[1]:
            raise ValueError(
                f"features must have shape (B, {q.shape[1]}), received shape {list(features.shape)}"
            )
        if features.dtype != q.dtype or features.device != q.device:
            raise TypeError(
                f"features must match the exemplars' dtype {q.dtype} and device {q.device}, "
                f"received {features.dtype} on {features.device}"
            )
        if targets.dtype != torch.int64 or targets.shape != features.shape[:1]:
            raise ValueError(
                f"targets must be an int64 tensor of shape ({features.shape[0]},), received "
                f"dtype {targets.dtype} and shape {list(targets.shape)}"
            )
        if targets.numel() == 0:
            return
        lo, hi = int(targets.min()), int(targets.max())
        c = self._has_exemplar.numel()
        targets = targets.to(q.device)
        if lo < 0 or hi >= c or not bool(self._has_exemplar[targets].all()):
            raise ValueError(
                f"every target must be a class with an exemplar (classes with exemplars: "
                f"{torch.nonzero(self._has_exemplar).flatten().tolist()}), received targets in "
                f"[{lo}, {hi}]"
            )
        if not bool(torch.isfinite(features).all()):
            raise ValueError("features must be finite (no NaN or inf)")

    @torch.no_grad()
    def step(  # type: ignore[override]
        self, features: Tensor, targets: Tensor, closure: Callable[[], object] | None = None
    ) -> Tensor:
        """Apply eqs. 12-14 to one batch.

        Args:
            features: ``(B, m)`` projected training features, the exemplars' dtype and device.
            targets: ``(B,)`` int64 true classes; each must have at least one exemplar.
            closure: called first when given, as ``torch.optim`` does; Lightning's manual
                optimisation (``LightningOptimizer.step(features=..., targets=...)``) passes
                one that runs its hooks. LVQ needs no gradients, so it may do nothing.

        Returns:
            Tensor: 0-dimensional int64, the number of misclassified samples in the batch (each
            judged when it was used: in order for ``"sequential"``, at the start of the step for
            ``"vectorized"``).
        """
        if closure is not None:
            with torch.enable_grad():
                closure()
        self._check_batch(features, targets)
        group = self.param_groups[0]
        lr = float(group["lr"])
        attract = self.epoch < int(group["attract_epochs"])
        if group["mode"] == "sequential":
            return self._sequential(features, targets.to(features.device), lr, attract)
        return self._vectorized(features, targets.to(features.device), lr, attract)

    def _sequential(self, features: Tensor, targets: Tensor, lr: float, attract: bool) -> Tensor:
        q = self.exemplars.data
        labels = self._labels_list
        errors = 0
        for y, c in zip(features, targets.tolist(), strict=True):
            d = ((q - y) ** 2).sum(dim=1)
            s = int(torch.argmin(d))
            if labels[s] == c:
                if attract:
                    q[s] = q[s] + lr * (y - q[s])  # eq. 12
                continue
            errors += 1
            own = torch.where(self.exemplar_labels == c, d, torch.full_like(d, float("inf")))
            r = int(torch.argmin(own))
            q[s] = q[s] - lr * (y - q[s])  # eq. 13
            q[r] = q[r] + lr * (y - q[r])  # eq. 14
        return torch.tensor(errors)

    def _vectorized(self, features: Tensor, targets: Tensor, lr: float, attract: bool) -> Tensor:
        q = self.exemplars.data
        labels = self.exemplar_labels
        # argmax of Y.Q - |Q|^2/2 is argmin of |Y - Q|^2 (eq. 7).
        u = torch.addmm(-0.5 * (q * q).sum(dim=1), features, q.T)
        winners = u.argmax(dim=1)
        correct = labels[winners] == targets
        own = labels.unsqueeze(0) == targets.unsqueeze(1)
        nearest_own = torch.where(own, u, torch.full_like(u, float("-inf"))).argmax(dim=1)
        ones = torch.ones_like(targets, dtype=q.dtype)
        winner_sign = torch.where(correct, ones if attract else 0.0 * ones, -ones)
        own_sign = torch.where(correct, 0.0 * ones, ones)
        index = torch.cat([winners, nearest_own])
        sign = torch.cat([winner_sign, own_sign])
        pulled = torch.zeros_like(q).index_add_(0, index, features.repeat(2, 1) * sign[:, None])
        net = torch.zeros_like(q[:, 0]).index_add_(0, index, sign)
        count = torch.zeros_like(q[:, 0]).index_add_(0, index, (sign != 0).to(q.dtype))
        q.add_(lr * (pulled - net[:, None] * q) / count.clamp_min(1.0)[:, None])
        return (~correct).sum()
