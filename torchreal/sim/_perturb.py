r"""A structure's experiment with its release scaled or its springs off: what refine can fit.

Two model errors a measured record shows and a post-hoc model of the record cannot absorb,
because the response changes in shape, not only in level or time:

- the **release amplitude** a: the structure let go from a larger or smaller deflection than
  the model's. The release's departure from the static equilibrium :math:`q^*` is scaled,
  :math:`q_0 \to q^* + a\,(q_0 - q^*)` and :math:`\dot q_0 \to a\,\dot q_0`, and so are the
  prelude's controls a structure names as its excitation (the station's slew feed-forward: a
  slew a times as large; a generic structure's prelude is kept, as it may hold gains and
  switches). For a nonlinear unknown this is not a gain: the joint meets other segments of
  its curve.
- the **stiffness scale** s of named joints: their springs (MuJoCo's joint ``stiffness``)
  multiplied by s, the modes moved with them.

The equilibrium (:func:`equilibrium`) is the configuration of the hinge and slide joints where
the structure rests, its accelerations zero at zero rates, with the unknown at the centre of
its bounds: the stable one nearest the release, found by MuJoCo's least-squares
(:func:`mujoco.minimize.least_squares`) from the release (else from the reference
configuration ``qpos0``): ``qpos_spring`` without gravity, the sag under it, a pendulum's
hanging position even where ``qpos0`` holds it upright. Ball and free joints keep their
release values.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
from mujoco import minimize
from numpy.typing import NDArray

from torchreal.sim.plan import SimulationPlan

__all__ = ["STIFFNESS_BOUNDS", "departure", "equilibrium", "perturbed_plan", "sprung_joints"]

STIFFNESS_BOUNDS = (0.9, 1.1)
"""A stiffness scale's default bounds: the modes within about 5 %, as refine's frequency scale."""

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
# How small the accelerations must fall at the equilibrium, relative to the release's.
_BALANCE = 1e-6
# How far from its start a slide joint's equilibrium is searched, m (the search needs a box).
_SLIDE_SEARCH = 1e3


def _scalar_joint_ids(model: mujoco.MjModel) -> NDArray[np.int64]:
    """(n,) the ids of the hinge and slide joints."""
    kinds = (mujoco.mjtJoint.mjJNT_HINGE.value, mujoco.mjtJoint.mjJNT_SLIDE.value)
    return np.array([j for j in range(model.njnt) if int(model.jnt_type[j]) in kinds], np.int64)


def _scalar_joints(model: mujoco.MjModel) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The hinge and slide joints' addresses ``(qpos (n,), dof (n,))``."""
    ids = _scalar_joint_ids(model)
    return (
        np.asarray(model.jnt_qposadr[ids], dtype=np.int64),
        np.asarray(model.jnt_dofadr[ids], dtype=np.int64),
    )


def sprung_joints(model: mujoco.MjModel) -> tuple[str, ...]:
    """The names of the joints with a spring (``stiffness`` > 0), in the model's order."""
    return tuple(
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        for j in range(model.njnt)
        if float(model.jnt_stiffness[j]) > 0.0
    )


def equilibrium(plan: SimulationPlan, pattern: NDArray[np.float64]) -> NDArray[np.float64]:
    """(nq,) the static equilibrium the release's departure is measured from.

    The hinge and slide coordinates that zero their accelerations at rest, with ``pattern``
    (K,) in the unknown's elements and the controls off, and that are stable there (no
    acceleration grows with the departure), searched from the release, then from the reference
    configuration; every other coordinate is the release's.

    Raises:
        ValueError: neither search finds a stable equilibrium (the accelerations do not fall
            to a millionth of the release's, or grow away from where they vanish).
    """
    model = copy.copy(plan.model)
    plan.configure(model, pattern)
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, plan.initial_state, _STATE)
    qpos_adr, dof_adr = _scalar_joints(model)
    joint_ids = _scalar_joint_ids(model)
    release = data.qpos.copy()
    data.qvel[:] = 0.0
    data.ctrl[:] = 0.0
    if qpos_adr.size == 0:
        return release

    def accelerations(x: NDArray[np.float64]) -> NDArray[np.float64]:
        x = x.reshape(qpos_adr.size, -1)
        out = np.empty_like(x)
        for column in range(x.shape[1]):
            data.qpos[:] = release
            data.qpos[qpos_adr] = x[:, column]
            mujoco.mj_forward(model, data)
            out[:, column] = data.qacc[dof_adr]
        return out

    at_release = float(np.linalg.norm(accelerations(release[qpos_adr])))
    found = []
    hinge = model.jnt_type[joint_ids] == mujoco.mjtJoint.mjJNT_HINGE.value
    for start in (release[qpos_adr], np.asarray(model.qpos0[qpos_adr], dtype=np.float64)):
        # Within a turn of the start (a hinge's coordinate is periodic, and far out along it a
        # rounding-level balance hides), within the joints' limits.
        half = np.where(hinge, np.pi, _SLIDE_SEARCH)
        low, high = start - half, start + half
        limited = model.jnt_limited[joint_ids].astype(bool)
        ranges = model.jnt_range[joint_ids]
        low = np.where(limited, np.maximum(low, ranges[:, 0]), low)
        high = np.where(limited, np.minimum(high, ranges[:, 1]), high)
        x, _ = minimize.least_squares(
            np.clip(start, low, high),
            accelerations,
            bounds=[low, high],
            xtol=1e-12,
            gtol=1e-14,
            max_iter=500,
            verbose=minimize.Verbosity.SILENT,
        )
        left = float(np.linalg.norm(accelerations(x)))
        found.append(left)
        if (
            math.isfinite(left)
            and left <= _BALANCE * at_release + 1e-12
            and _stable(accelerations, x)
        ):
            rest = release.copy()
            rest[qpos_adr] = x
            return rest
    raise ValueError(
        "the structure has no stable static equilibrium near its release or its reference "
        f"configuration (the accelerations fall to {min(found):.3g}, from {at_release:.3g} at "
        "the release, or grow away from it), so its release cannot be scaled about one: fit "
        "it without the release amplitude"
    )


def _stable(
    accelerations: Callable[[NDArray[np.float64]], NDArray[np.float64]], x: NDArray[np.float64]
) -> bool:
    """Whether no acceleration grows with a departure from ``x``.

    The eigenvalues of minus the accelerations' Jacobian (a stiffness over an inertia) are all
    at least zero, to rounding.
    """
    step = 1e-6 * np.maximum(1.0, np.abs(x))
    base = accelerations(x)[:, 0]
    jacobian = (accelerations(x[:, None] + np.diag(step)) - base[:, None]) / step
    eigenvalues = np.linalg.eigvals(-jacobian).real
    scale = max(float(np.abs(eigenvalues).max(initial=0.0)), 1e-12)
    return bool(np.all(eigenvalues >= -1e-6 * scale))


def departure(plan: SimulationPlan, rest: NDArray[np.float64]) -> float:
    """How far the release starts from ``rest``: the largest hinge or slide offset or rate."""
    qpos_adr, _ = _scalar_joints(plan.model)
    nq, nv = plan.model.nq, plan.model.nv
    offsets = plan.initial_state[1 + qpos_adr] - rest[qpos_adr]
    rates = plan.initial_state[1 + nq : 1 + nq + nv]
    return float(max(np.abs(offsets).max(initial=0.0), np.abs(rates).max(initial=0.0)))


def perturbed_plan(
    plan: SimulationPlan,
    *,
    release: float = 1.0,
    stiffness: float = 1.0,
    joints: Sequence[int] = (),
    rest: NDArray[np.float64] | None = None,
    controls: Sequence[int] = (),
) -> SimulationPlan:
    """``plan`` released ``release`` times as far, ``joints``' springs ``stiffness`` as stiff.

    Args:
        plan: the structure's experiment.
        release: the release amplitude a (see the module).
        stiffness: the springs' scale s.
        joints: ids of the joints whose springs are scaled.
        rest: (nq,) the equilibrium (:func:`equilibrium`); needed when ``release`` is not 1.
        controls: ids of the actuators whose prelude controls are the excitation, scaled by a.
    """
    model = plan.model
    if stiffness != 1.0 and len(joints):
        model = copy.copy(plan.model)
        ids = np.asarray(joints, dtype=np.int64)
        model.jnt_stiffness[ids] = plan.model.jnt_stiffness[ids] * stiffness
    state, control = plan.initial_state, plan.control
    if release != 1.0:
        if rest is None:
            raise ValueError("a scaled release needs the equilibrium it is scaled about")
        nq, nv = model.nq, model.nv
        state = np.array(plan.initial_state)
        qpos_adr, _ = _scalar_joints(model)
        qpos = state[1 : 1 + nq]
        qpos[qpos_adr] = rest[qpos_adr] + release * (qpos[qpos_adr] - rest[qpos_adr])
        state[1 + nq : 1 + nq + nv] *= release
        control = np.array(plan.control)
        columns = np.asarray(controls, dtype=np.int64)
        control[: int(plan.rows[0]), columns] *= release  # the prelude's steps
    return dataclasses.replace(plan, model=model, initial_state=state, control=control)
