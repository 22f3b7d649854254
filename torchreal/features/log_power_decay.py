r"""Log-power decay features of a vibration response (eqs. 15-16 of Gluck, Dai and Karplus).

The paper samples the angular acceleration every :math:`\Delta t = 0.01` s for 50 s (5000
samples), sums its square over a window of two periods of the station's dominant mode, takes the
logarithm, smooths it with a centred moving average (:math:`L = R = 25`) and samples the result at
256 points. This file is that pipeline as batched tensor ops.

The window belongs to the structure (two periods of its dominant mode:
``torchreal.sim.default_window(structure)``), so callers pass it. 0.2 defaulted it to the
station's; a call without ``window`` still gets the station's window, derived the same way, with
a ``DeprecationWarning``, until torchreal 0.4.
"""

import warnings
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from torchreal._checks import _check_floating, _require
from torchreal.sim.dominant import deprecated_station_window

__all__ = ["LogPowerDecay", "log_power_decay", "log_power_features", "sample_indices"]


def _deprecated_window(caller: str, stacklevel: int) -> float:
    """Warn that ``caller`` was given no window and return the station's (0.2's default)."""
    window, _ = deprecated_station_window()
    warnings.warn(
        f"{caller} without window is deprecated and the default goes in torchreal 0.4: the "
        f"station's {window:g} s is assumed for now. Pass the structure's "
        f"window, torchreal.sim.default_window(structure), or the features recorded in the "
        f"model directory",
        DeprecationWarning,
        stacklevel=stacklevel + 1,
    )
    return window


def _window_samples(dt: float, window: float) -> int:
    if not dt > 0.0:
        raise ValueError(f"dt must be positive, received {dt}")
    if not window > 0.0:
        raise ValueError(f"window must be positive, received {window}")
    samples = int(round(window / dt))
    if samples < 1:
        raise ValueError(
            f"window / dt must round to at least one sample, received window={window}, dt={dt}"
        )
    return samples


def _smallest_normal(dtype: torch.dtype) -> float:
    # ``torch.finfo`` is not available in TorchScript; these are its ``tiny`` values.
    if dtype == torch.float64:
        return 2.2250738585072014e-308
    if dtype == torch.float16:
        return 6.103515625e-05
    return 1.1754943508222875e-38  # float32 and bfloat16


def _windowed_power(responses: Tensor, window_samples: int) -> Tensor:
    """Sliding sum of squares over ``window_samples`` samples, without cumulative-sum cancellation.

    A plain ``cumsum`` difference loses the decayed tail: far into a decaying response the window
    sum is many orders of magnitude below the running total. Instead the series is cut into
    blocks of one window length; a window starting at offset ``j`` of block ``b`` is the suffix
    sum of block ``b`` from ``j`` plus the prefix sum of block ``b + 1`` up to ``j - 1`` (the
    van Herk / Gil-Werman split). Both are sums of at most ``window_samples`` non-negative terms,
    so the relative error stays a few ulps however far the signal has decayed, and the cost is
    two cumulative sums instead of ``window_samples`` passes.
    """
    length = responses.shape[-1]
    w = window_samples
    num_blocks = length // w + 2
    power = responses * responses
    blocks = F.pad(power, (0, num_blocks * w - length)).reshape(
        list(responses.shape[:-1]) + [num_blocks, w]
    )
    prefix = torch.cumsum(blocks, dim=-1)
    suffix = torch.cumsum(blocks.flip(-1), dim=-1).flip(-1)
    # shifted_prefix[b, j] = sum of block b up to j - 1 (zero for j = 0).
    shifted_prefix = F.pad(prefix[..., :-1], (1, 0))
    sums = (suffix[..., :-1, :] + shifted_prefix[..., 1:, :]).flatten(-2)
    return sums[..., : length - w + 1]


def sample_indices(num_valid: int, num_points: int, device: torch.device | None = None) -> Tensor:
    r"""Indices of the ``num_points`` samples taken from the ``num_valid`` valid values of s.

    The points are spread evenly over the whole valid part, first and last included, with exact
    integer arithmetic (no floating-point rounding ties):

    .. math::

        k_j = \left\lfloor \frac{j\,(n_{valid} - 1)}{n_{points} - 1} \right\rfloor,
        \qquad j = 0, \dots, n_{points} - 1.

    Args:
        num_valid: number of valid moving-average values, ``>= num_points``.
        num_points: number of samples, ``>= 1`` (one point takes index 0).
        device: device of the result.

    Returns:
        Tensor: ``(num_points,)`` int64 indices, strictly increasing when
        ``num_valid >= num_points``.

    Example:
        >>> sample_indices(10, 4).tolist()
        [0, 3, 6, 9]
    """
    j = torch.arange(num_points, dtype=torch.int64, device=device)
    if num_points == 1:
        return j
    return torch.div(j * (num_valid - 1), num_points - 1, rounding_mode="floor")


def log_power_decay(
    responses: Tensor,
    *,
    dt: float = 0.01,
    window: float | None = None,
    left: int = 25,
    right: int = 25,
    num_points: int = 256,
    floor: float | None = None,
) -> Tensor:
    r"""Log-power decay signal of vibration responses, sampled at ``num_points`` points.

    With :math:`W = \operatorname{round}(\text{window} / \Delta t)` samples per window (the
    window in seconds is the structure's), eq. 15 is the windowed power

    .. math::

        q(t) = \sum_{i=0}^{W-1} a^2(t + i\,\Delta t), \qquad (15)

    :math:`r(t) = \log \max(q(t), q_{floor})` and eq. 16 the centred moving average

    .. math::

        s(t) = \frac{1}{L + R + 1} \sum_{i=-L}^{R} r(t + i\,\Delta t). \qquad (16)

    The OCR of eq. 16 is garbled; the :math:`1/(L+R+1)` normalisation over :math:`i=-L..R` is the
    reading consistent with "moving average" and :math:`L = R = 25`.

    Only windows lying wholly inside the record are used: for :math:`T` samples, q has
    :math:`T - W + 1` values (window start times :math:`0, \Delta t, \dots`), s has
    :math:`n_{valid} = T - W + 1 - L - R` values, the k-th centred on q's value ``k + left``.
    The ``num_points`` outputs are s at the evenly spread indices of :func:`sample_indices`, so
    for the paper's numbers (T = 5000) output j is s at window start time
    :math:`(25 + \lfloor 4814 j / 255 \rfloor)\,\Delta t`.

    Log floor: q is clamped below at ``floor`` before the logarithm, by default the smallest
    positive normal number of the dtype (``torch.finfo(dtype).tiny``: log = -87.3 in float32,
    -708.4 in float64), so silent stretches give a finite value rather than ``-inf``; above the
    floor the logarithm is exact, and its gradient is zero below it.

    Args:
        responses: ``(..., T)`` accelerations sampled every ``dt`` seconds (any unit; a unit
            change shifts every feature by the same constant ``2 log c``), floating point.
        dt: sampling interval in seconds.
        window: power window in seconds, the structure's
            (``torchreal.sim.default_window(structure)``). ``None`` (deprecated, goes in 0.4)
            warns and takes the station's window.
        left: number of earlier samples L in the moving average.
        right: number of later samples R in the moving average.
        num_points: number of output samples.
        floor: lower clamp of q before the log, in squared response units; ``None`` for the
            dtype's smallest normal number.

    Returns:
        Tensor: ``(..., num_points)`` log-power decay features (log of squared response units),
        same dtype and device as ``responses``.

    Raises:
        TypeError: if ``responses`` is not a floating-point tensor.
        ValueError: on a 0-dimensional input, too few samples for the window, the moving average
            and ``num_points`` distinct points, non-finite values, or bad options.

    Example:
        >>> t = torch.arange(5000) * 0.01
        >>> a = torch.exp(-0.1 * t) * torch.sin(2 * torch.pi * 2.0 * t)
        >>> s = log_power_decay(a, window=1.0)  # two periods of the 2 Hz mode
        >>> s.shape
        torch.Size([256])
        >>> bool((s[1:] < s[:-1]).all())  # decaying power, decreasing features
        True
    """
    if window is None:
        window = _deprecated_window("log_power_decay", stacklevel=2)
    return _log_power_decay(responses, dt, window, left, right, num_points, floor)


def _log_power_decay(
    responses: Tensor,
    dt: float,
    window: float,
    left: int,
    right: int,
    num_points: int,
    floor: float | None,
) -> Tensor:
    # Positional core of ``log_power_decay``: TorchScript rejects keyword-only defaults.
    _check_floating(responses, "responses")
    if responses.dim() < 1:
        raise ValueError(
            f"responses must have shape (..., T) with at least one dimension, "
            f"received shape {list(responses.shape)}"
        )
    if left < 0 or right < 0:
        raise ValueError(f"left and right must be >= 0, received left={left}, right={right}")
    if num_points < 1:
        raise ValueError(f"num_points must be >= 1, received {num_points}")
    w = _window_samples(dt, window)
    length = responses.shape[-1]
    needed = w - 1 + left + right + num_points
    if length < needed:
        raise ValueError(
            f"responses must have at least window/dt - 1 + left + right + num_points = {needed} "
            f"samples in the last dimension, received shape {list(responses.shape)}"
        )
    tiny = _smallest_normal(responses.dtype) if floor is None else floor
    if not tiny > 0.0:
        raise ValueError(f"floor must be positive, received {floor}")

    power = _windowed_power(responses, w)  # eq. 15, (..., T - W + 1)
    log_power = torch.log(power.clamp_min(tiny))
    # Finiteness is checked on the row sums of log q rather than on the input: every sample
    # enters some window, NaN and inf propagate through the sums and the log, and finite q
    # gives |log q| < 710, so the row sum cannot overflow. One reduction instead of an
    # elementwise isfinite pass over the whole input (which cost more than the log).
    _require(
        torch.isfinite(log_power.sum(dim=-1)).all(),
        f"responses must be finite (no NaN or inf) and small enough that their squares do not "
        f"overflow; received a tensor of shape {list(responses.shape)} that is not",
    )
    num_valid = power.shape[-1] - left - right
    idx = sample_indices(num_valid, num_points, device=responses.device)
    # Only the sampled points of eq. 16 are averaged: gather their (L + R + 1)-wide windows
    # (num_points * (L + R + 1) values, far fewer than a moving average over every sample).
    width = left + right + 1
    offsets = torch.arange(width, dtype=torch.int64, device=responses.device)
    positions = (idx.unsqueeze(1) + offsets.unsqueeze(0)).flatten()
    windows = log_power.index_select(-1, positions)
    return windows.reshape(list(log_power.shape[:-1]) + [num_points, width]).mean(dim=-1)


def log_power_features(responses: Any, **options: Any) -> np.ndarray:
    """:func:`log_power_decay` of a NumPy array (N, T), computed and returned in float64.

    The feature map the dichotomy measures variation on by default in the training job (what
    the classifier sees). ``options`` are :func:`log_power_decay`'s keywords; ``window``, the
    structure's, is needed (without it, the deprecated station default warns).

    Example:
        >>> log_power_features(np.random.default_rng(0).normal(size=(2, 5000)), window=0.5).shape
        (2, 256)
    """
    x = torch.from_numpy(np.ascontiguousarray(responses, dtype=np.float64))
    if options.get("window") is None:
        options = {**options, "window": _deprecated_window("log_power_features", stacklevel=2)}
    return log_power_decay(x, **options).numpy()


class LogPowerDecay(nn.Module):
    r"""Module form of :func:`log_power_decay` (eqs. 15-16); holds the options, no parameters.

    A fitted model's features also hold the record it was fitted on: ``num_samples`` samples
    every ``dt`` seconds. Any other record length is then refused (``ValueError``) in eager
    mode and TorchScript, and by the shape guard of a ``torch.export`` program (the length is
    a static dimension there), because log-power features of a record of another duration
    describe another experiment: they are computable, and wrong.

    Args:
        dt: sampling interval in seconds.
        window: power window in seconds (rounded to ``round(window / dt)`` samples), the
            structure's (``torchreal.sim.default_window(structure)``). ``None`` (deprecated,
            goes in 0.4) warns and takes the station's window.
        left: earlier samples L of the centred moving average.
        right: later samples R of the centred moving average.
        num_points: number of output features.
        floor: lower clamp of the power before the log; ``None`` for ``finfo(dtype).tiny``.
        num_samples: the record length T every input must have; ``None`` accepts any
            ``T >= min_samples``.

    Shape:
        - Input: ``(..., T)`` responses sampled every ``dt`` seconds.
        - Output: ``(..., num_points)``.

    Example:
        >>> LogPowerDecay(window=0.5)(torch.randn(3, 5000)).shape
        torch.Size([3, 256])
        >>> LogPowerDecay(window=0.5, num_samples=5000)(torch.randn(3, 3000))  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: responses must have 5000 samples every 0.01 s, the record this model ...
    """

    num_samples: int | None

    def __init__(
        self,
        dt: float = 0.01,
        window: float | None = None,
        left: int = 25,
        right: int = 25,
        num_points: int = 256,
        floor: float | None = None,
        num_samples: int | None = None,
    ) -> None:
        super().__init__()
        if window is None:
            window = _deprecated_window("LogPowerDecay", stacklevel=2)
        self.window_samples = _window_samples(dt, window)
        if left < 0 or right < 0:
            raise ValueError(f"left and right must be >= 0, received left={left}, right={right}")
        if num_points < 1:
            raise ValueError(f"num_points must be >= 1, received {num_points}")
        if floor is not None and not floor > 0.0:
            raise ValueError(f"floor must be positive, received {floor}")
        self.dt = float(dt)
        self.window = float(window)
        self.left = int(left)
        self.right = int(right)
        self.num_points = int(num_points)
        self.floor = floor
        if num_samples is not None and (
            int(num_samples) != num_samples or num_samples < self.min_samples
        ):
            raise ValueError(
                f"num_samples must be an integer >= {self.min_samples} (the window, the moving "
                f"average and {self.num_points} points), received {num_samples!r}"
            )
        self.num_samples = None if num_samples is None else int(num_samples)

    @property
    def min_samples(self) -> int:
        """Shortest accepted response length T."""
        return self.window_samples - 1 + self.left + self.right + self.num_points

    def forward(self, responses: Tensor) -> Tensor:
        """Features ``(..., num_points)`` of ``responses`` ``(..., T)``."""
        expected = self.num_samples
        if expected is not None and (responses.dim() < 1 or responses.shape[-1] != expected):
            raise ValueError(
                f"responses must have {expected} samples every {self.dt} s, the record this "
                f"model was fitted on; received shape {list(responses.shape)}"
            )
        return _log_power_decay(
            responses, self.dt, self.window, self.left, self.right, self.num_points, self.floor
        )

    def extra_repr(self) -> str:
        """Options shown in the module's ``repr``."""
        return (
            f"dt={self.dt}, window={self.window}, left={self.left}, right={self.right}, "
            f"num_points={self.num_points}, floor={self.floor}, num_samples={self.num_samples}"
        )
