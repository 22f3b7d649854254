"""Private input checks shared by the layers, in a form TorchScript and ``torch.export`` accept.

Eager mode and TorchScript raise ``ValueError`` on non-finite input. Under ``torch.export`` (and
``torch.compile``) a Python ``if`` on a tensor value is a data-dependent branch that cannot be
traced, so the same check becomes ``torch._assert_async``, which the exported program runs and
which raises ``RuntimeError`` with the same message.
"""

import torch
from torch import Tensor


@torch.jit.unused
def _is_compiling() -> bool:
    # ``torch.jit.unused`` keeps TorchScript from compiling the ``torch.compiler`` call;
    # callers reach it only under ``if not torch.jit.is_scripting()``.
    return torch.compiler.is_compiling()


def _tracing() -> bool:
    """True while ``torch.export``/``torch.compile`` traces the caller (never under TorchScript)."""
    if torch.jit.is_scripting():
        return False
    return _is_compiling()


def _check_finite(x: Tensor, name: str) -> None:
    """Raise if ``x`` holds NaN or infinity (``ValueError``; ``RuntimeError`` when exported)."""
    message = f"{name} must be finite (no NaN or inf)"
    if _tracing():
        torch._assert_async(torch.isfinite(x).all(), message)
        return
    if not bool(torch.isfinite(x).all()):
        raise ValueError(
            message + f"; received a tensor of shape {list(x.shape)} with non-finite values"
        )


def _require(condition: Tensor, message: str) -> None:
    """Raise ``ValueError`` with ``message`` unless the 0-dim bool ``condition`` holds."""
    if _tracing():
        torch._assert_async(condition, message)
        return
    if not bool(condition):
        raise ValueError(message)


def _check_floating(x: Tensor, name: str) -> None:
    """Raise ``TypeError`` unless ``x`` is a floating-point tensor."""
    if not x.is_floating_point():
        raise TypeError(f"{name} must be a floating-point tensor, received dtype {x.dtype}")
