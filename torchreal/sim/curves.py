r"""An unknown of several curves: a joint's damping and its stiffness, each through its knots.

One curve is what the paper realizes: an odd piecewise-linear damping torque (or spring torque)
of one abscissa. A joint that softens as it damps needs two at once, and a structure may carry
curves at different joints. :class:`UnknownCurve` is one of them; a
:class:`~torchreal.sim.Structure` given a list of them (``unknown=[...]``) realizes their knot
values as one vector, the curves end to end in the order given,

.. math::
    \theta = (\theta^{(1)}_1, \ldots, \theta^{(1)}_{K_1}, \;\ldots,\;
    \theta^{(C)}_1, \ldots, \theta^{(C)}_{K_C}),

over the product of their boxes (:class:`~torchreal.sim._space.PiecewiseLinearSpace` with
``sizes``). In a config, ``unknown`` is then a list of mappings::

    unknown:
      - {kind: stiffness, knots: [0.005, 0.01, 0.015, 0.02], lower: 80, upper: 120}
      - {kind: damping, knots: [0.1, 0.2, 0.4, 0.6], upper: 2.0}

each with its own ``knots``, ``lower`` and ``upper`` (a slope or one value per knot, as for one
curve) and optionally ``joints`` (default the structure's ``joints``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.sim.elements import UnknownKind

__all__ = ["CURVE_KEYS", "UnknownCurve", "curves_from_options"]

CURVE_KEYS = ("kind", "knots", "lower", "upper", "joints")
"""The keys of one curve in a config's ``unknown`` list."""

Bound = Callable[[NDArray[np.float64]], ArrayLike]


@dataclass(frozen=True, eq=False)
class UnknownCurve:
    """One curve of the unknown: its kind, knots, bounds and joints.

    Equality is identity (the knots are an array).

    Attributes:
        kind: ``"damping"`` (a function of the joint rate) or ``"stiffness"`` (of the
            deflection from ``springref``).
        knots: (K_c,) positive, strictly increasing abscissae (rad/s or m/s; rad or m).
        lower: lower bound, a function of the abscissa or (K_c,) values; default 0.
        upper: upper bound, likewise; default unbounded.
        joints: the joints it acts at; default the structure's ``joints``.
    """

    kind: UnknownKind
    knots: ArrayLike
    lower: Bound | ArrayLike | None = None
    upper: Bound | ArrayLike | None = None
    joints: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("damping", "stiffness"):
            raise ValueError(
                f"unknown: a curve's kind must be 'damping' or 'stiffness', got {self.kind!r}"
            )
        if isinstance(self.joints, str):
            object.__setattr__(self, "joints", (self.joints,))
        elif self.joints is not None:
            object.__setattr__(self, "joints", tuple(self.joints))


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def _bound(value: Any, knots: NDArray[np.float64], name: str) -> Bound | ArrayLike | None:
    """A config's bound: a slope (the bound is ``slope * |x|``) or one value per knot."""
    if value is None or callable(value):
        return value
    if _is_number(value):
        slope = float(value)
        return lambda x: slope * np.abs(x)
    if not (
        isinstance(value, Sequence | np.ndarray)
        and not isinstance(value, str)
        and all(_is_number(v) for v in value)
    ):
        raise TypeError(
            f"{name} must be a slope (a number) or a list of one number per knot, got {value!r}"
        )
    values = np.asarray(value, dtype=np.float64)
    if values.shape != knots.shape:
        raise ValueError(
            f"{name} must be a slope or one value per knot ({knots.size}), received "
            f"{values.size} values"
        )
    return values


def curves_from_options(items: Sequence[Any], *, where: str = "unknown") -> list[UnknownCurve]:
    """The curves of a config's ``unknown`` list (mappings, or :class:`UnknownCurve` as they are).

    Raises:
        ValueError: an empty list, an unknown or missing key, or a bound with another count
            than the knots; the message names the item.
        TypeError: an item that is not a mapping, or a key of the wrong type.
    """
    if not items:
        raise ValueError(f"{where} must list at least one curve")
    curves = []
    for i, item in enumerate(items):
        name = f"{where}[{i}]"
        if isinstance(item, UnknownCurve):
            curves.append(item)
            continue
        if not isinstance(item, Mapping):
            raise TypeError(f"{name} must be a mapping with keys {list(CURVE_KEYS)}, got {item!r}")
        extra = sorted(set(item) - set(CURVE_KEYS))
        if extra:
            raise ValueError(f"{name}: unknown keys {extra}; the keys are {list(CURVE_KEYS)}")
        missing = [key for key in ("kind", "knots") if key not in item]
        if missing:
            raise ValueError(f"{name}: missing {missing}")
        knots = item["knots"]
        if not (
            isinstance(knots, Sequence | np.ndarray)
            and not isinstance(knots, str)
            and len(knots) > 0
            and all(_is_number(x) for x in knots)
        ):
            raise TypeError(f"{name}.knots must be a non-empty list of numbers, got {knots!r}")
        joints = item.get("joints")
        if joints is not None and not (
            isinstance(joints, str)
            or (isinstance(joints, Sequence) and joints and all(isinstance(j, str) for j in joints))
        ):
            raise TypeError(f"{name}.joints must be a name or a list of names, got {joints!r}")
        array = np.asarray(knots, dtype=np.float64)
        curves.append(
            UnknownCurve(
                kind=item["kind"],
                knots=array,
                lower=_bound(item.get("lower"), array, f"{name}.lower"),
                upper=_bound(item.get("upper"), array, f"{name}.upper"),
                joints=None
                if joints is None
                else tuple([joints] if isinstance(joints, str) else joints),
            )
        )
    return curves
