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


def _check_dtype(x: Tensor, dtype: torch.dtype, name: str) -> None:
    """Raise ``TypeError`` unless ``x`` has ``dtype`` (``RuntimeError`` when exported).

    A model computes in the dtype of its weights, and a float64 record meeting float32 weights
    would fail deep inside a matrix product; this says so at the door. Under ``torch.export``
    the dtype of the example input is fixed when tracing, so the check becomes the program's
    own metadata assertion, which runs on every call ("Tensor dtype mismatch!").
    """
    if _tracing():
        torch.ops.aten._assert_tensor_metadata(x, dtype=dtype)
        return
    if x.dtype != dtype:
        raise TypeError(
            f"{name} must have dtype {_dtype_name(dtype)}, the dtype this model computes in; "
            f"received {_dtype_name(x.dtype)} (convert with .to({_dtype_name(dtype)}))"
        )


def _dtype_name(dtype: torch.dtype) -> str:
    # TorchScript prints a dtype as its enum number; name the usual ones.
    if dtype == torch.float32:
        return "torch.float32"
    if dtype == torch.float64:
        return "torch.float64"
    if dtype == torch.float16:
        return "torch.float16"
    if dtype == torch.bfloat16:
        return "torch.bfloat16"
    return "a non-floating dtype"
