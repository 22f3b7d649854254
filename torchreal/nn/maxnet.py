r"""Maxnet: the iterative winner-take-all second layer (eqs. 9-11 of Gluck, Dai and Karplus).

Each unit inhibits every other with weight :math:`-\epsilon` and excites itself with weight 1,
through a threshold-linear function, until one unit (or one group of equal units) stays positive:

.. math::

    u_i(t+1) = f\Big(\sum_j w_{ij} u_j(t)\Big)
             = f\Big(u_i(t) - \epsilon \sum_{j \ne i} u_j(t)\Big), \qquad (9)

    w_{ij} = \begin{cases} 1 & i = j \\ -\epsilon & i \ne j \end{cases},
    \quad \epsilon < \frac1n, \qquad (10)
    \qquad f(u) = \begin{cases} u & u > 0 \\ 0 & u \le 0 \end{cases}. \qquad (11)

The OCR of eqs. 9-11 is garbled; the above is the standard Lippmann maxnet they describe.
"""

from typing import NamedTuple

import torch
from torch import Tensor, nn

from torchreal._checks import _check_finite, _check_floating, _tracing

__all__ = ["MaxNet", "MaxNetResult", "maxnet"]


class MaxNetResult(NamedTuple):
    """Output of :func:`maxnet`.

    Attributes:
        winners: ``(...)`` int64 index of the winning unit, ``-1`` where not converged.
        converged: ``(...)`` bool, whether the iteration ended with one positive value left.
        iterations: ``(...)`` int64 iterations of eq. 9 each row took (the row's own stop).
    """

    winners: Tensor
    converged: Tensor
    iterations: Tensor


def _initial_state(scores: Tensor) -> Tensor:
    # Shift and scale each row onto [0, 1] (the maximum exactly 1: (hi - lo) / (hi - lo)). The
    # halving is exact and keeps hi - lo finite for any finite input. A constant row becomes all
    # ones, a full tie. Units at exactly 0 (the row minimum) start inactive: they cannot win.
    half = scores * 0.5
    lo = half.amin(dim=-1, keepdim=True)
    spread = half.amax(dim=-1, keepdim=True) - lo
    safe = torch.where(spread > 0, spread, torch.ones_like(spread))
    return torch.where(spread > 0, (half - lo) / safe, torch.ones_like(half))


def _smallest_normal(dtype: torch.dtype) -> float:
    if dtype == torch.float64:
        return 2.2250738585072014e-308
    if dtype == torch.float16:
        return 6.103515625e-05
    return 1.1754943508222875e-38


def _adaptive_step(u: Tensor, active: Tensor) -> Tensor:
    # Eq. 9 with epsilon = 1/k, rescaled to maximum 1. For u_i - (S - u_i)/k = ((k+1) u_i - S)/k
    # the common factor 1/k cancels in the rescaling, so it is never applied. A converged row
    # (positive units all exactly 1, k of them) is a fixed point bit for bit: (k+1) - k = 1 and
    # 0 - k < 0; so is a failed all-zero row (the clamp avoids 0/0).
    total = u.sum(dim=-1, keepdim=True)
    v = torch.relu(u * (active + 1) - total)
    return v / v.amax(dim=-1, keepdim=True).clamp_min(_smallest_normal(u.dtype))


def _adaptive_counts(u: Tensor) -> tuple[Tensor, Tensor]:
    # Number of positive units and of units at the maximum 1; equal counts mean converged.
    # int64 counts: exact, and no dtype conversion on the hot path.
    return (u > 0).sum(dim=-1, keepdim=True), (u == 1).sum(dim=-1, keepdim=True)


def _plain_step(u: Tensor, epsilon: float) -> Tensor:
    # Eq. 9 literally: u_i - epsilon * sum_{j != i} u_j, through the threshold of eq. 11.
    total = u.sum(dim=-1, keepdim=True)
    return torch.relu(u - epsilon * (total - u))


def _plain_status(u: Tensor) -> tuple[Tensor, Tensor]:
    # converged: every positive unit holds the same value (one winner, or an exact tie);
    # stopped: converged, or every unit is 0 (failed; it cannot recover).
    top = u.amax(dim=-1)
    low = torch.where(u > 0, u, torch.full_like(u, float("inf"))).amin(dim=-1)
    converged = low == top
    return converged, converged | (top <= 0)


def _adaptive_eager(u: Tensor, max_iter: int) -> tuple[Tensor, Tensor, Tensor]:
    # Converged rows are fixed points, so the whole batch iterates until every row has converged
    # (early exit); no masking is needed.
    active, at_top = _adaptive_counts(u)
    iters = torch.zeros(u.shape[:-1], dtype=torch.int64, device=u.device)
    it = 0
    while it < max_iter:
        pending = (active != at_top).squeeze(-1)
        if not bool(pending.any()):
            break
        iters = iters + pending
        u = _adaptive_step(u, active)
        active, at_top = _adaptive_counts(u)
        it += 1
    converged = ((active == at_top) & (active > 0)).squeeze(-1)
    return u > 0, converged, iters


def _plain_eager(u: Tensor, epsilon: float, max_iter: int) -> tuple[Tensor, Tensor, Tensor]:
    # A plain-form tie keeps shrinking, so stopped rows must leave: they are written out and
    # dropped from the working set, and late iterations touch only the undecided rows.
    num_rows = u.shape[0]
    rows = torch.arange(num_rows, device=u.device)
    survivors = torch.zeros(u.shape, dtype=torch.bool, device=u.device)
    converged_out = torch.zeros(num_rows, dtype=torch.bool, device=u.device)
    iters_out = torch.zeros(num_rows, dtype=torch.int64, device=u.device)
    converged, stopped = _plain_status(u)
    it = 0
    while True:
        if it >= max_iter:
            stopped = torch.ones_like(stopped)
        if bool(stopped.any()):
            done = rows[stopped]
            survivors[done] = u[stopped] > 0
            converged_out[done] = converged[stopped]
            iters_out[done] = it
            keep = ~stopped
            rows, u = rows[keep], u[keep]
            if rows.numel() == 0:
                break
        u = _plain_step(u, epsilon)
        converged, stopped = _plain_status(u)
        it += 1
    return survivors, converged_out, iters_out


@torch.jit.unused
def _iterate_traced(
    u: Tensor, epsilon: float | None, max_iter: int
) -> tuple[Tensor, Tensor, Tensor]:
    # ``torch.export`` path: a ``torch.while_loop`` keeps the early exit in the exported graph.
    # TorchScript cannot compile ``while_loop``, hence ``torch.jit.unused``. Same step and
    # status functions as the eager path, so the same survivors; stopped rows are frozen.
    def status(u: Tensor) -> tuple[Tensor, Tensor]:
        if epsilon is None:
            active, at_top = _adaptive_counts(u)
            converged = ((active == at_top) & (active > 0)).squeeze(-1)
            return converged, converged | (active == 0).squeeze(-1)
        return _plain_status(u)

    def step(u: Tensor) -> Tensor:
        if epsilon is None:
            return _adaptive_step(u, _adaptive_counts(u)[0])
        return _plain_step(u, epsilon)

    def cond(it: Tensor, u: Tensor, stopped: Tensor, iters: Tensor) -> Tensor:
        return (it < max_iter) & ~stopped.all()

    def body(
        it: Tensor, u: Tensor, stopped: Tensor, iters: Tensor
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        u = torch.where(stopped.unsqueeze(-1), u, step(u))
        iters = iters + (~stopped).to(iters.dtype)
        return it + 1, u, status(u)[1], iters

    it0 = torch.zeros((), dtype=torch.int64, device=u.device)
    iters0 = torch.zeros(u.shape[:-1], dtype=torch.int64, device=u.device)
    _, u, _, iters = torch.while_loop(cond, body, (it0, u, status(u)[1], iters0))
    return u > 0, status(u)[0], iters


def _maxnet(scores: Tensor, epsilon: float | None, max_iter: int) -> MaxNetResult:
    # Positional core of ``maxnet`` (TorchScript rejects keyword-only defaults).
    _check_floating(scores, "scores")
    if scores.dim() < 1 or scores.shape[-1] < 1:
        raise ValueError(
            f"scores must have shape (..., n) with n >= 1, received shape {list(scores.shape)}"
        )
    n = scores.shape[-1]
    if epsilon is not None and not 0.0 < epsilon < 1.0 / n:
        raise ValueError(f"epsilon must lie in (0, 1/n) = (0, 1/{n}), received {epsilon}")
    if max_iter < 0:
        raise ValueError(f"max_iter must be >= 0, received {max_iter}")
    _check_finite(scores, "scores")
    batch_shape = scores.shape[:-1]
    flat = scores.reshape(-1, n)
    u = _initial_state(flat)
    if _tracing():
        survivors, converged, iters = _iterate_traced(u, epsilon, max_iter)
    elif epsilon is None:
        survivors, converged, iters = _adaptive_eager(u, max_iter)
    else:
        survivors, converged, iters = _plain_eager(u, epsilon, max_iter)
    # Read-out among the survivors: the largest input, first index on ties (torch.argmax).
    candidates = torch.where(survivors, flat, torch.full_like(flat, float("-inf")))
    winners = torch.where(converged, candidates.argmax(dim=-1), torch.full_like(iters, -1))
    return MaxNetResult(
        winners.reshape(batch_shape), converged.reshape(batch_shape), iters.reshape(batch_shape)
    )


def maxnet(scores: Tensor, *, epsilon: float | None = None, max_iter: int = 10_000) -> MaxNetResult:
    r"""Winner-take-all by the maxnet iteration (eqs. 9-11), batched over leading dimensions.

    The inputs are first shifted and scaled per row onto :math:`[0, 1]`,
    :math:`u_i(0) = (x_i - \min x) / (\max x - \min x)` (the paper feeds the similarities u of
    eq. 8, which may be negative; eq. 11 would silence negative inputs at once), then eq. 9 runs
    on all rows at once; a row stops when its positive units all hold the same value, and the
    whole batch stops when every row has (early exit).

    **Schedules.** ``epsilon`` set: the paper's plain form with constant inhibition
    (``1/65`` for 64 units: mean 69, max 343 iterations on Gaussian scores).
    ``epsilon=None`` (default): adaptive inhibition :math:`\epsilon_t = 1/k_t`, :math:`k_t` the
    number of positive units, followed by rescaling the row to maximum 1. It gives the same
    answer in a handful of iterations:

    1. *Order is kept.* For fixed :math:`S = \sum_j u_j`, unit i maps to
       :math:`f((1 + \epsilon) u_i - \epsilon S)`, non-decreasing in :math:`u_i` (strictly while
       positive), so the largest unit stays largest and equal units stay equal. In floating point
       every rounding is monotone, so this holds weakly: the input maximum always holds the
       largest value.
    2. *The maximum survives.* With k active units, :math:`\sum_{j \ne \max} u_j \le (k-1)
       u_{\max}`, so :math:`u_{\max}(t+1) \ge (1 - \epsilon (k-1))\, u_{\max}(t) > 0` for any
       :math:`\epsilon < 1/(k-1)`; :math:`\epsilon = 1/k` (also the largest value safe under an
       exact tie, where the bound is attained) leaves at least :math:`u_{\max}/k`.
    3. *It is fast.* Writing the active units as :math:`u_i = \mu + d_i` (mean :math:`\mu`), one
       step with :math:`\epsilon = 1/k` gives :math:`u_i \leftarrow \mu/k + (1 + 1/k)\, d_i`: the
       spread relative to the mean grows :math:`k + 1`-fold per step, and every unit below
       :math:`\mu - \mu/(k+1)` dies at once. A near tie of relative gap :math:`\delta` is resolved
       in about :math:`\log(1/\delta) / \log 3` steps instead of :math:`\log(1/\delta) / (2
       \epsilon)`.
    4. *Rescaling changes nothing.* Eq. 9 is positively homogeneous, :math:`\phi(c u) = c\,
       \phi(u)` for :math:`c > 0`, so dividing by the maximum only prevents the underflow that
       the :math:`\mu/k` shrinkage would otherwise reach.

    **Read-out and ties.** The winner is the largest *input* among the units still positive, the
    lowest index on ties (as ``torch.argmax``). In exact arithmetic the survivors are exactly the
    tied maxima, so this only breaks ties; in floating point it also undoes rounding that merged
    two nearly equal units. By 1., the input maximum is always a survivor, so for both schedules
    the winner equals ``scores.argmax(-1)`` exactly, whenever the iteration converges.

    **Non-convergence.** A row that is not converged after ``max_iter`` iterations, or whose units
    all reached 0 (possible only through rounding, for :math:`n \gtrsim
    1/\sqrt{\text{eps}}`), gets ``converged=False`` and winner ``-1``.

    Args:
        scores: ``(..., n)`` similarities, finite, floating point.
        epsilon: constant lateral inhibition in :math:`(0, 1/n)`; ``None`` for the adaptive
            schedule.
        max_iter: upper bound on iterations of eq. 9.

    Returns:
        MaxNetResult: ``winners`` ``(...)`` int64, ``converged`` ``(...)`` bool and
        ``iterations`` ``(...)`` int64.

    Raises:
        TypeError: on a non-floating ``scores``.
        ValueError: on a bad shape, ``epsilon``, ``max_iter`` or non-finite scores.

    Example:
        >>> x = torch.tensor([[0.2, 0.9, 0.5, 0.9], [3.0, 1.0, 2.0, 0.0]])
        >>> maxnet(x).winners
        tensor([1, 0])
        >>> maxnet(x, epsilon=0.2).winners
        tensor([1, 0])
    """
    return _maxnet(scores, epsilon, max_iter)


class MaxNet(nn.Module):
    """Module form of :func:`maxnet`: the winner's index, with a clear error on non-convergence.

    Args:
        epsilon: constant inhibition in ``(0, 1/n)`` (the paper's plain form); ``None`` for the
            adaptive schedule of :func:`maxnet` (same answer, far fewer iterations).
        max_iter: upper bound on iterations.
        strict: if True, a row that does not converge raises ``RuntimeError`` (in an exported
            program an asynchronous assertion, also ``RuntimeError``; TorchScript wraps it in
            ``torch.jit.Error``); if False its winner is ``-1``.

    Shape:
        - Input: ``(..., n)`` scores.
        - Output: ``(...)`` int64 winner indices.

    Example:
        >>> MaxNet()(torch.tensor([[1.0, 5.0, 5.0], [2.0, 0.0, 1.0]]))
        tensor([1, 0])
    """

    def __init__(
        self, epsilon: float | None = None, max_iter: int = 10_000, strict: bool = True
    ) -> None:
        super().__init__()
        if epsilon is not None and not 0.0 < epsilon < 1.0:
            raise ValueError(f"epsilon must lie in (0, 1/n), received {epsilon}")
        if max_iter < 0:
            raise ValueError(f"max_iter must be >= 0, received {max_iter}")
        self.epsilon = epsilon
        self.max_iter = int(max_iter)
        self.strict = bool(strict)

    def forward(self, scores: Tensor) -> Tensor:
        """Winner indices ``(...)`` of ``scores`` ``(..., n)``."""
        result = _maxnet(scores, self.epsilon, self.max_iter)
        if self.strict:
            message = f"maxnet did not converge within max_iter={self.max_iter} iterations"
            if _tracing():
                torch._assert_async(result.converged.all(), message)
            elif not bool(result.converged.all()):
                failed = int((~result.converged).sum())
                raise RuntimeError(message + f" for {failed} of {result.converged.numel()} rows")
        return result.winners

    def extra_repr(self) -> str:
        """Options shown in the module's ``repr``."""
        return f"epsilon={self.epsilon}, max_iter={self.max_iter}, strict={self.strict}"
