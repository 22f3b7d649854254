r"""Native nonlinear joint elements: a piecewise-linear torque as clamped affine actuators.

A continuous, odd, piecewise-linear function that is flat past its last knot is exactly a sum of
clamped linear terms,

.. math::
    f(v) = \sum_{i=1}^{K} c_i \operatorname{clamp}(v, -x_i, x_i), \qquad
    c_i = s_i - s_{i+1}, \quad s_{K+1} = 0,

where :math:`s_i` is the slope of segment i, between knots :math:`x_{i-1}` and :math:`x_i`
(:math:`x_0 = 0`). Each term is one MuJoCo actuator with affine bias
:math:`-c_i v` clamped by its force range :math:`\pm |c_i| x_i`, so MuJoCo evaluates the torque
itself, at every stage of the RK4 step, with no Python in the loop.
"""

from __future__ import annotations

from typing import Literal

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["UnknownKind", "clamp_coefficients", "add_clamped_elements", "set_clamped_elements"]

UnknownKind = Literal["damping", "stiffness"]


def segment_slopes(knots: ArrayLike, values: ArrayLike) -> NDArray[np.float64]:
    """Slopes of the K segments of the piecewise-linear curves, (..., K).

    Args:
        knots: (K,) positive, strictly increasing knots.
        values: (..., K) curve values at the knots; the curve passes through the origin.
    """
    knots = np.asarray(knots, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    grid = np.concatenate([[0.0], knots])
    full = np.concatenate([np.zeros(values.shape[:-1] + (1,)), values], axis=-1)
    return np.diff(full, axis=-1) / np.diff(grid)


def clamp_coefficients(knots: ArrayLike, values: ArrayLike) -> NDArray[np.float64]:
    """Coefficients :math:`c_i` of the clamp decomposition of piecewise-linear curves, (..., K).

    Args:
        knots: (K,) positive, strictly increasing knots :math:`x_i`.
        values: (..., K) curve values :math:`f(x_i)`.

    Returns:
        (..., K) float64 :math:`c_i = s_i - s_{i+1}` with :math:`s_{K+1} = 0`.
    """
    slopes = segment_slopes(knots, values)
    return slopes - np.concatenate([slopes[..., 1:], np.zeros(slopes.shape[:-1] + (1,))], -1)


def element_name(joint: str, i: int, kind: UnknownKind) -> str:
    """The actuator name of clamp term ``i`` of the unknown ``kind`` at ``joint``."""
    return f"{joint}_{kind}{i}"


def add_clamped_elements(
    spec: mujoco.MjSpec, joint: str, num_knots: int, kind: UnknownKind
) -> None:
    """Add ``num_knots`` clamped affine actuators acting on ``joint`` to ``spec``.

    Their parameters are placeholders until :func:`set_clamped_elements` sets them per model.
    For ``kind="damping"`` the actuator's bias is linear in the joint velocity; for
    ``kind="stiffness"`` in the joint position measured from the joint's ``springref``.
    """
    for i in range(num_knots):
        actuator = spec.add_actuator(
            name=element_name(joint, i, kind), target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        actuator.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        actuator.gainprm[0] = 0.0
        actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-1.0, 1.0]
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def set_clamped_elements(
    model: mujoco.MjModel,
    actuator_ids: NDArray[np.int64],
    knots: NDArray[np.float64],
    values: NDArray[np.float64],
    kind: UnknownKind,
    reference: float = 0.0,
) -> None:
    """Write the curve ``values`` (K,) into the clamp actuators ``actuator_ids`` (K,) of ``model``.

    The total actuator torque on the joint is then :math:`-f(v)` for ``kind="damping"``
    (v the joint velocity) and :math:`-f(q - q_{ref})` for ``kind="stiffness"``.
    """
    c = clamp_coefficients(knots, values)
    model.actuator_biasprm[actuator_ids] = 0.0
    if kind == "damping":
        model.actuator_biasprm[actuator_ids, 2] = -c
    else:
        model.actuator_biasprm[actuator_ids, 1] = -c
        model.actuator_biasprm[actuator_ids, 0] = c * reference
    limit = np.abs(c) * knots
    model.actuator_forcerange[actuator_ids, 0] = -limit
    model.actuator_forcerange[actuator_ids, 1] = limit
