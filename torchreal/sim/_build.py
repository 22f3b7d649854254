"""Building a structure: its MJCF loaded, checked and compiled with the unknown's elements.

Also the experiment's starting point: the initial state, the axis a 3-D sensor is projected on
and the inertia at the unknown's joints (the release itself is :mod:`torchreal.sim._release`'s,
the response's entries :mod:`torchreal.sim._response`'s).

Each function raises ``ValueError`` (``TypeError`` for a wrong type) naming the constructor's
argument at fault, so :class:`~torchreal.sim.Structure` reports what it was given.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.sim.elements import UnknownKind, element_name

__all__ = [
    "INTEGRATORS",
    "available_cpus",
    "bound_values",
    "check_joints_and_sensors",
    "check_prelude",
    "compile_model",
    "element_ids",
    "full_inertia",
    "initial_quantities",
    "load_spec",
    "object_id",
    "spring_references",
]

Bound = Callable[[NDArray[np.float64]], ArrayLike]

INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
"""The ``integrator`` option's names for MuJoCo's integrators."""


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def full_inertia(model: mujoco.MjModel, data: mujoco.MjData) -> NDArray[np.float64]:
    """The dense (nv, nv) joint-space inertia matrix at ``data``'s configuration."""
    inertia = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, inertia)  # MuJoCo >= 4
    except TypeError:
        mujoco.mj_fullM(model, inertia, data.qM)
    return inertia


def load_spec(spec: mujoco.MjSpec | str | os.PathLike[str]) -> mujoco.MjSpec:
    """A fresh ``MjSpec`` of ``spec`` (a spec, copied; an XML string; or an XML file's path)."""
    if isinstance(spec, mujoco.MjSpec):
        return spec.copy() if hasattr(spec, "copy") else mujoco.MjSpec.from_string(spec.to_xml())
    if isinstance(spec, str) and spec.lstrip().startswith("<"):
        return mujoco.MjSpec.from_string(spec)
    if isinstance(spec, (str, os.PathLike)):
        return mujoco.MjSpec.from_file(str(spec))
    raise TypeError(f"spec must be an MjSpec, an XML string or a path, got {type(spec).__name__}")


def bound_values(
    bound: Bound | ArrayLike | None, knots: NDArray[np.float64], default: float, name: str
) -> NDArray[np.float64]:
    """The bound ``name`` at ``knots`` (K,): a function of them, K values, or None (default)."""
    if bound is None:
        return np.full_like(knots, default)
    values = np.asarray(bound(knots) if callable(bound) else bound, dtype=np.float64)
    if values.shape != knots.shape:
        raise ValueError(f"{name} must give one value per knot {knots.shape}, got {values.shape}")
    return values


def compile_model(
    spec: mujoco.MjSpec,
    *,
    joints: Sequence[str],
    sensors: Sequence[str],
    integrator: str,
    timestep: float,
    structural_damping: bool,
) -> mujoco.MjModel:
    """Compile ``spec`` with ``integrator`` and ``timestep`` (s), its joint damping kept or zeroed.

    Raises:
        ValueError: ``spec`` has no joint or no sensor of one of the names.
    """
    for name in joints:
        if spec.joint(name) is None:
            raise ValueError(f"joints: the model has no joint named {name!r}")
    for name in sensors:
        if spec.sensor(name) is None:
            raise ValueError(f"sensors: the model has no sensor named {name!r}")
    spec.option.integrator = INTEGRATORS[integrator]
    spec.option.timestep = timestep
    model = spec.compile()
    if not structural_damping:
        model.dof_damping[:] = 0.0
    return model


def object_id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of ``model``'s object ``name`` of ``kind``; -1 where there is none."""
    return int(mujoco.mj_name2id(model, kind, name))


def check_joints_and_sensors(
    model: mujoco.MjModel, joints: Sequence[str], sensors: Sequence[str]
) -> None:
    """Refuse a joint that is not a hinge or a slide, and a sensor that is not 1-D or 3-D."""
    allowed = (mujoco.mjtJoint.mjJNT_HINGE.value, mujoco.mjtJoint.mjJNT_SLIDE.value)
    for name in joints:
        kind = int(model.jnt_type[object_id(model, mujoco.mjtObj.mjOBJ_JOINT, name)])
        if kind not in allowed:
            raise ValueError(f"joints: {name!r} must be a hinge or slide joint, got {kind}")
    for name in sensors:
        dim = model.sensor_dim[object_id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)]
        if dim not in (1, 3):
            raise ValueError(f"sensors: {name!r} must be 1-D or 3-D, got dimension {dim}")


def element_ids(
    model: mujoco.MjModel, joints: Sequence[str], num_knots: int, unknown: UnknownKind
) -> NDArray[np.int64]:
    """(J, K) actuator ids of the clamp elements that carry the unknown, one row per joint."""
    return np.array(
        [
            [
                object_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, element_name(j, i, unknown))
                for i in range(num_knots)
            ]
            for j in joints
        ]
    )


def spring_references(model: mujoco.MjModel, joints: Sequence[str]) -> NDArray[np.float64]:
    """(J,) each joint's spring reference position (``qpos_spring``), rad or m."""
    return np.array(
        [
            model.qpos_spring[model.jnt_qposadr[object_id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]]
            for j in joints
        ]
    )


def initial_quantities(
    model: mujoco.MjModel, data: mujoco.MjData, joints: Sequence[str]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The experiment's start, from ``data`` at the release: ``(state, axis, inverse_inertia)``.

    Returns:
        (nstate,) the full physics state; (3,) the first joint's axis in the world frame, on
        which a 3-D sensor of the response is projected; (J,) the diagonal of the inverse
        joint-space inertia at each joint's degree of freedom.
    """
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    axis = data.xaxis[object_id(model, mujoco.mjtObj.mjOBJ_JOINT, joints[0])].copy()
    inverse = np.linalg.inv(full_inertia(model, data))
    dofs = [model.jnt_dofadr[object_id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints]
    return state, axis, np.diag(inverse)[dofs]


def check_prelude(prelude: ArrayLike | None, nu: int) -> NDArray[np.float64]:
    """The prelude (n_prelude, nu) as float64, checked; none is (0, nu).

    Args:
        prelude: controls of the model's own ``nu`` actuators, one row per sample interval.
        nu: the number of the model's own actuators (the unknown's elements not counted).
    """
    if prelude is None:
        return np.zeros((0, nu))
    prelude = np.asarray(prelude, dtype=np.float64)
    if prelude.ndim != 2 or prelude.shape[1] != nu:
        raise ValueError(
            f"prelude must be (n_prelude, {nu}) controls for the model's own "
            f"actuators, got shape {prelude.shape}"
        )
    if not np.all(np.isfinite(prelude)):
        raise ValueError("prelude must be finite")
    return prelude
