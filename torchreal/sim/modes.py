"""Modal analysis of a structure linearised about its initial state, unknown element included."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from torchreal.sim._build import full_inertia, object_id
from torchreal.sim.structure import Structure

__all__ = ["ModalAnalysis", "modal_analysis"]


@dataclass(frozen=True)
class ModalAnalysis:
    r"""Flexible modes of a structure, rigid-body modes (below 1 mHz) left out.

    Attributes:
        frequencies: (n,) undamped natural frequencies in Hz, ascending.
        mode_shapes: (nv, n) mass-normalised mode shapes, :math:`\phi^T M \phi = I`.
        damping_ratios: (n,) modal damping ratios :math:`\phi^T C \phi / (2\omega)`, the
            unknown's linear coefficient included.
        unknown_participation: (n,) :math:`\sum_j \phi_j^2` over the unknown's joints, in
            1/(kg m^2): a linear damper c at those joints adds :math:`c p / (2\omega)` to the
            mode's damping ratio. Zero means the joints do not move in the mode.
        unknown_share: (n,) fraction of each mode's damping that the unknown supplies.
        eigenvalues: (2 nv,) eigenvalues of the damped first-order system in 1/s.
    """

    frequencies: NDArray[np.float64]
    mode_shapes: NDArray[np.float64]
    damping_ratios: NDArray[np.float64]
    unknown_participation: NDArray[np.float64]
    unknown_share: NDArray[np.float64]
    eigenvalues: NDArray[np.complex128]

    def nearest(self, frequency: float) -> int:
        """Index of the mode whose frequency is nearest ``frequency`` (Hz)."""
        return int(np.argmin(np.abs(self.frequencies - frequency)))


def _acceleration_jacobians(
    model: mujoco.MjModel, data: mujoco.MjData, eps: float = 1e-6
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Central differences of qacc in the tangent space of qpos, and in qvel: two (nv, nv)."""
    qpos0, qvel0 = data.qpos.copy(), data.qvel.copy()
    dq, dv = np.zeros((model.nv, model.nv)), np.zeros((model.nv, model.nv))
    for j in range(model.nv):
        columns = []
        for sign in (1.0, -1.0):
            tangent = np.zeros(model.nv)
            tangent[j] = sign * eps
            data.qpos[:] = qpos0
            mujoco.mj_integratePos(model, data.qpos, tangent, 1.0)
            data.qvel[:] = qvel0
            mujoco.mj_forward(model, data)
            columns.append(data.qacc.copy())
        dq[:, j] = (columns[0] - columns[1]) / (2 * eps)
        columns = []
        for sign in (1.0, -1.0):
            data.qpos[:] = qpos0
            data.qvel[:] = qvel0
            data.qvel[j] += sign * eps
            mujoco.mj_forward(model, data)
            columns.append(data.qacc.copy())
        dv[:, j] = (columns[0] - columns[1]) / (2 * eps)
    data.qpos[:], data.qvel[:] = qpos0, qvel0
    mujoco.mj_forward(model, data)
    return dq, dv


def modal_analysis(
    structure: Structure, linear_coefficient: float | Sequence[float] = 0.0
) -> ModalAnalysis:
    r"""Modes of ``structure`` about its initial state, with its actuators off.

    The unknown is set to the linear law :math:`f(x) = c x` (c = ``linear_coefficient``, N m s/rad
    for damping, N m/rad for stiffness) at every abscissa, past the last knot too, exact for
    small motions. Stiffness and damping come from
    central differences of MuJoCo's accelerations, :math:`K = -M \partial\ddot q/\partial q`,
    :math:`C = -M \partial \ddot q/\partial \dot q`, so any spring, damper or actuator the model
    holds is included; the undamped modes solve :math:`K \phi = \omega^2 M \phi`.

    Args:
        structure: the structure.
        linear_coefficient: c, the slope of the unknown's linear law; for an unknown of
            several curves, one slope per curve (a single one must then be 0).

    Raises:
        ValueError: a nonzero single slope for an unknown of several curves, or another count
            of slopes than curves.
    """
    curves = structure.curves
    if np.ndim(linear_coefficient) == 0:
        if len(curves) > 1 and float(linear_coefficient) != 0:  # type: ignore[arg-type]
            raise ValueError(
                f"the unknown holds {len(curves)} curves: give linear_coefficient one slope "
                "per curve"
            )
        slopes = [float(linear_coefficient)] * len(curves)  # type: ignore[arg-type]
    else:
        slopes = [float(c) for c in linear_coefficient]  # type: ignore[union-attr]
        if len(slopes) != len(curves):
            raise ValueError(
                f"linear_coefficient must give one slope per curve ({len(curves)}), received "
                f"{len(slopes)}"
            )
    space = structure.parameter_space
    model = copy.copy(structure.mj_model)
    structure.configure(
        model,
        np.concatenate(
            [c * space.knots[part] for c, part in zip(slopes, space.segments, strict=True)]
        ),
    )
    # The law c x everywhere, not flat past the last knot: a release past it (a stiffness
    # released from its last knot's deflection) would otherwise linearise to no spring at all.
    for curve in structure.plan.curves:
        model.actuator_forcelimited[curve.element_ids.ravel()] = 0
    data = mujoco.MjData(model)
    mujoco.mj_setState(
        model, data, structure.plan.initial_state, mujoco.mjtState.mjSTATE_FULLPHYSICS.value
    )
    data.ctrl[:] = 0.0
    mujoco.mj_forward(model, data)
    inertia = full_inertia(model, data)
    dq, dv = _acceleration_jacobians(model, data)
    stiffness, damping = -inertia @ dq, -inertia @ dv
    stiffness = 0.5 * (stiffness + stiffness.T)
    omega2, shapes = scipy.linalg.eigh(stiffness, inertia)
    flexible = omega2 > (2 * np.pi * 1e-3) ** 2
    omega, shapes = np.sqrt(omega2[flexible]), shapes[:, flexible]
    # The unknown's joints: every curve's (the structure's own for one curve at them).
    unknown_joints = tuple(dict.fromkeys(j for curve in curves for j in curve.joints or ()))
    joints = [object_id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in unknown_joints]
    dofs = [model.jnt_dofadr[j] for j in joints]
    participation = np.sum(shapes[dofs] ** 2, axis=0)
    modal_damping = np.einsum("in,ij,jn->n", shapes, damping, shapes)
    ratios = modal_damping / (2 * omega)
    # The damping the unknown adds at all its joints (its damping curves that act at each).
    added = sum(
        c
        for c, curve in zip(slopes, curves, strict=True)
        if curve.kind == "damping" and set(curve.joints or ()) == set(unknown_joints)
    )
    if added:
        share = np.divide(
            added * participation,
            modal_damping,
            out=np.zeros_like(omega),
            where=modal_damping > 0,
        )
    else:
        share = np.zeros_like(omega)
    nv = model.nv
    system = np.block([[np.zeros((nv, nv)), np.eye(nv)], [dq, dv]])
    return ModalAnalysis(
        frequencies=omega / (2 * np.pi),
        mode_shapes=shapes,
        damping_ratios=ratios,
        unknown_participation=participation,
        unknown_share=share,
        eigenvalues=np.linalg.eigvals(system),
    )
