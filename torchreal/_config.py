"""Checks of configuration values: each names the option it refuses and what it received.

The training job checks every option with these before anything is simulated, so a bad value
ends in ``error: <option> must be ...`` and exit status 2, never a traceback or a wasted run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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


def fraction(name: str, value: Any, *, closed: bool = False) -> float:
    """``value`` in (0, 1) (``closed``: [0, 1]), or an error naming ``name``."""
    result = number(name, value, positive=False)
    inside = 0.0 <= result <= 1.0 if closed else 0.0 < result < 1.0
    if not inside:
        interval = "[0, 1]" if closed else "(0, 1)"
        raise ValueError(f"{name} must lie in {interval}, received {value!r}")
    return result


def integer(name: str, value: Any, *, minimum: int = 1, maximum: int | None = None) -> int:
    """``value`` as an int in [minimum, maximum], or an error naming ``name``.

    A float is refused even when whole (``3000.7`` or ``3.0`` where a count is meant).
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer, received {value!r}")
    if value < minimum or (maximum is not None and value > maximum):
        bound = f"at least {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ValueError(f"{name} must be {bound}, received {value!r}")
    return int(value)


def choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``, or an error naming ``name``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, received {value!r}")
    return str(value)


def numbers(
    name: str, values: Any, *, positive: bool = True, allow_inf: bool = False, empty: bool = False
) -> tuple[float, ...]:
    """A list of numbers, each checked as :func:`number` checks one, naming ``name[i]``."""
    if isinstance(values, str) or not isinstance(values, Sequence):
        raise TypeError(f"{name} must be a list of numbers, received {values!r}")
    if not values and not empty:
        raise ValueError(f"{name} must not be empty")
    return tuple(
        number(f"{name}[{i}]", v, positive=positive, allow_inf=allow_inf)
        for i, v in enumerate(values)
    )
