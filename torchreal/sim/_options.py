"""Checks of numeric options, shared by the structures and their descriptions."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def number(name: str, value: Any, *, positive: bool = True, allow_inf: bool = False) -> float:
    """``value`` as a float, or an error naming the option ``name``.

    Refused: anything but a real number (``TypeError``; a bool too), NaN, an infinity (``+inf``
    passes with ``allow_inf``), and with ``positive`` a value that is not above zero
    (``ValueError``).
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a number, received {value!r}")
    result = float(value)
    if math.isnan(result) or (math.isinf(result) and not (allow_inf and result > 0)):
        kind = "a finite number or +inf" if allow_inf else "a finite number"
        raise ValueError(f"{name} must be {kind}, received {value!r}")
    if positive and not result > 0:
        raise ValueError(f"{name} must be positive, received {value!r}")
    return result
