"""The release: the state a structure's experiment starts from, and whether it moves from there.

The start is the model's reference configuration (``qpos0``, at rest), a keyframe of the model,
or ``initial``, values by joint name: ``{"qpos": {JOINT: value, ...}, "qvel": {JOINT: value,
...}}``, in MuJoCo's joint coordinates (rad or m, whatever the compiler's ``angle``; rad/s or
m/s); the joints it does not name keep ``qpos0`` and rest. Only hinge and slide joints, one
value each, can be named; a ball or free joint's start is a keyframe's.

A structure that does not move once released cannot show its unknown. The rule
(:func:`release_peak`): the experiment is simulated once at the centre of the bounds (the
midpoint of ``lower`` and ``upper`` at each knot; the lower bound where the upper is
unbounded), through the prelude and the first tenth of the record (at most
:data:`PROBE_MAX_SAMPLES` samples); the structure is refused
if the unknown's abscissa at its joints (the rate for damping, the deflection from the spring
reference for stiffness) stays under 1 % of the first knot (of each curve, for an unknown of
several): released at an equilibrium at rest
it is exactly zero, while a structure that moves as its knots say reaches them (over the probe,
the station's gimbal rate peaks at 3.8 times its first knot, the appendage's root rate at 3.5
times its). The floor sits two orders of magnitude under the motion the knots are
placed for, and far above the rounding-level drift of a structure at an equilibrium.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from torchreal.sim.plan import SimulationPlan

__all__ = [
    "PROBE_FRACTION",
    "PROBE_MAX_SAMPLES",
    "RELEASE_FRACTION",
    "check_initial",
    "probe_pattern",
    "release_data",
    "release_peak",
]

RELEASE_FRACTION = 0.01
"""A structure is refused when its unknown's abscissa peaks under this fraction of the first
knot over the probe (see the module's rule)."""

PROBE_FRACTION = 0.1
"""The share of the record the probe simulates after the prelude."""

PROBE_MAX_SAMPLES = 4096
"""The most samples the probe simulates after the prelude (a record of a million samples is
refused for its size by the training job, not after a tenth of it was simulated)."""

_KEYS = ("qpos", "qvel")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def check_initial(model: mujoco.MjModel, initial: Any) -> dict[str, dict[str, float]]:
    """``initial`` checked against ``model``: known keys, hinge or slide joints, finite values.

    Args:
        model: the compiled model.
        initial: ``{"qpos": {JOINT: value}, "qvel": {JOINT: value}}``; either key may be left
            out.

    Returns:
        the same values as floats.

    Raises:
        TypeError: ``initial`` or one of its parts is not a mapping, or a value not a number.
        ValueError: an unknown key, a joint the model lacks, a ball or free joint, a value
            that is not finite, or a ``qpos`` outside a limited joint's range; naming it.
    """
    if not isinstance(initial, Mapping):
        raise TypeError(
            f"initial must be a mapping {{qpos: {{...}}, qvel: {{...}}}}, received {initial!r}"
        )
    unknown = sorted(set(initial) - set(_KEYS))
    if unknown:
        raise ValueError(f"initial: unknown keys {unknown}; the keys are {list(_KEYS)}")
    checked: dict[str, dict[str, float]] = {}
    allowed = (mujoco.mjtJoint.mjJNT_HINGE.value, mujoco.mjtJoint.mjJNT_SLIDE.value)
    for key, values in initial.items():
        if not isinstance(values, Mapping):
            raise TypeError(f"initial.{key} must map joint names to numbers, received {values!r}")
        checked[key] = {}
        for name, value in values.items():
            where = f"initial.{key}.{name}"
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, str(name))
            if joint < 0:
                raise ValueError(f"{where}: the model has no joint named {name!r}")
            kind = int(model.jnt_type[joint])
            if kind not in allowed:
                label = mujoco.mjtJoint(kind).name.removeprefix("mjJNT_").lower()
                raise ValueError(
                    f"{where}: {name!r} is a {label} joint, whose state "
                    "is more than one value; initial sets hinge and slide joints only (start "
                    "from a keyframe of the model instead)"
                )
            if not _is_number(value) or not math.isfinite(value):
                raise (ValueError if _is_number(value) else TypeError)(
                    f"{where} must be a finite number, received {value!r}"
                )
            low, high = model.jnt_range[joint]
            if key == "qpos" and model.jnt_limited[joint] and not low <= value <= high:
                raise ValueError(
                    f"{where} = {value!r} lies outside the joint's range [{low:g}, {high:g}] "
                    "(rad or m): the limit would throw it back at the start"
                )
            checked[key][str(name)] = float(value)
    return checked


def release_data(
    model: mujoco.MjModel, *, keyframe: str | None, initial: Mapping[str, Any] | None
) -> mujoco.MjData:
    """The model's data at the start of the experiment, forward dynamics computed.

    Args:
        model: the compiled model.
        keyframe: a keyframe's name, or None.
        initial: values by joint name (:func:`check_initial`), or None.

    Raises:
        ValueError: both ``keyframe`` and ``initial`` are given, no keyframe of that name, or
            ``initial`` fails :func:`check_initial`.
    """
    if keyframe is not None and initial is not None:
        raise ValueError(
            f"keyframe and initial both set the start (received keyframe={keyframe!r} and "
            f"initial={dict(initial)!r}); give one of them"
        )
    data = mujoco.MjData(model)
    if keyframe is not None:
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            raise ValueError(f"keyframe: the model has no keyframe named {keyframe!r}")
        mujoco.mj_resetDataKeyframe(model, data, key)
    if initial is not None:
        checked = check_initial(model, initial)
        for key, values in checked.items():
            for name, value in values.items():
                joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
                if key == "qpos":
                    data.qpos[model.jnt_qposadr[joint]] = value
                else:
                    data.qvel[model.jnt_dofadr[joint]] = value
    mujoco.mj_forward(model, data)
    return data


def probe_pattern(lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.float64]:
    """(K,) the centre of the bounds, the lower bound where the upper is unbounded."""
    return np.where(np.isfinite(upper), 0.5 * (lower + upper), lower)


def release_peak(
    plan: SimulationPlan,
    pattern: NDArray[np.float64],
    *,
    qpos_adr: Sequence[NDArray[np.int64]],
    dof_adr: Sequence[NDArray[np.int64]],
    substeps: int,
) -> tuple[NDArray[np.float64], float]:
    """The largest |abscissa| of each curve of the unknown at its joints over the probe.

    Args:
        plan: the structure's experiment.
        pattern: (K,) the unknown's values at the knots to probe with.
        qpos_adr: per curve of ``plan.curves``, (J_c,) its joints' addresses in ``qpos``.
        dof_adr: per curve, (J_c,) their addresses in ``qvel``.
        substeps: integration steps per sample.

    Returns:
        ``(peaks, seconds)``: (C,) each curve's peak in rad/s or m/s (damping) or rad or m
        (stiffness, from the spring reference) over the states every step of the probe starts
        from, from the release (the first recorded step's) on, NaN where the probe diverged;
        the recorded time the probe covers, s.
    """
    model = copy.copy(plan.model)
    plan.configure(model, pattern)
    samples = max(1, min(math.ceil(PROBE_FRACTION * plan.num_samples), PROBE_MAX_SAMPLES))
    first = int(plan.rows[0])
    nstep = first + samples * substeps
    states, _ = rollout.rollout(
        model, mujoco.MjData(model), plan.initial_state[None], plan.control[None, :nstep]
    )
    # A diverged MuJoCo simulation is reset and goes on: its clock jumps back.
    expected = plan.initial_state[0] + plan.timestep * np.arange(1, nstep + 1)
    seconds = samples * substeps * plan.timestep
    diverged = np.full(len(plan.curves), math.nan)
    if not np.all(np.abs(states[0, :, 0] - expected) < 0.5 * plan.timestep):
        return diverged, seconds
    # Row s holds the state after step s, the state step s + 1 starts from.
    starts = np.concatenate([plan.initial_state[None], states[0, :-1]])[first:]
    peaks = []
    for curve, qpos, dof in zip(plan.curves, qpos_adr, dof_adr, strict=True):
        # mjSTATE_FULLPHYSICS begins with the time, then qpos (nq), then qvel (nv).
        if curve.kind == "damping":
            abscissa = starts[:, 1 + model.nq + dof]
        else:
            abscissa = starts[:, 1 + qpos] - curve.references
        if not np.all(np.isfinite(abscissa)):
            return diverged, seconds
        peaks.append(float(np.abs(abscissa).max()))
    return np.array(peaks), seconds
