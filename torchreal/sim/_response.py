"""The response: the mean of MuJoCo sensors and of joint quantities read from MuJoCo's state.

Each entry of a structure's ``sensors`` is either the name of a sensor of the model, or a joint
quantity spelled ``"qpos:JOINT"``, ``"qvel:JOINT"`` or ``"qacc:JOINT"``: the coordinate (rad or
m), the rate (rad/s or m/s) or the acceleration (rad/s^2 or m/s^2) of a hinge or slide joint,
so that a model without sensors needs no edit. Every entry is read at the state each recorded
step starts from, where MuJoCo computes its sensors.

``qpos`` and ``qvel`` are recorded by ``jointpos`` and ``jointvel`` sensors added to the
compiled model (they read exactly ``qpos[jnt_qposadr]`` and ``qvel[jnt_dofadr]``), so every
backend records them as it records any sensor. MuJoCo has no sensor of ``qacc``: the plan
carries weights on ``qacc`` instead (:attr:`SimulationPlan.qacc_weights
<torchreal.sim.plan.SimulationPlan.qacc_weights>`), and the rollout engine computes ``qacc`` at
those states with ``mj_forward``. A structure whose response names no joint quantity compiles
exactly the model it did before they existed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "QUANTITIES",
    "ResponseEntry",
    "add_joint_sensors",
    "parse_response",
    "response_weights",
]

QUANTITIES = ("qpos", "qvel", "qacc")
"""The joint quantities a response may name, as ``"QUANTITY:JOINT"``."""

_SENSOR_OF = {"qpos": mujoco.mjtSensor.mjSENS_JOINTPOS, "qvel": mujoco.mjtSensor.mjSENS_JOINTVEL}
_PREFIX = "torchreal:"  # the added sensors' names, apart from any a model could mean to name


@dataclass(frozen=True)
class ResponseEntry:
    """One entry of the response: a sensor of the model, or a joint quantity.

    Attributes:
        spelling: the entry as given (``"tip_angacc"``, ``"qvel:root"``).
        quantity: ``"qpos"``, ``"qvel"`` or ``"qacc"``; None for a sensor.
        target: the sensor's or the joint's name.
    """

    spelling: str
    quantity: str | None
    target: str

    @property
    def sensor(self) -> str | None:
        """The name of the sensor that records the entry; None for ``qacc``, which none does."""
        if self.quantity is None:
            return self.target
        if self.quantity == "qacc":
            return None
        return f"{_PREFIX}{self.spelling}"


def parse_response(names: Sequence[str]) -> tuple[ResponseEntry, ...]:
    """The entries of ``sensors``: a ``"qpos:"``, ``"qvel:"`` or ``"qacc:"`` prefix names a joint.

    Raises:
        TypeError: an entry is not a string.
        ValueError: a joint quantity without a joint's name.
    """
    entries = []
    for name in names:
        if not isinstance(name, str):
            raise TypeError(f"sensors must be names, received {name!r}")
        quantity, colon, joint = name.partition(":")
        if colon and quantity in QUANTITIES:
            if not joint:
                raise ValueError(f"sensors: {name!r} names no joint; spell it '{quantity}:JOINT'")
            entries.append(ResponseEntry(name, quantity, joint))
        else:
            entries.append(ResponseEntry(name, None, name))
    return tuple(entries)


def add_joint_sensors(spec: mujoco.MjSpec, entries: Sequence[ResponseEntry]) -> None:
    """Add to ``spec`` the ``jointpos``/``jointvel`` sensors of the ``qpos``/``qvel`` entries.

    Raises:
        ValueError: a joint quantity names a joint ``spec`` lacks or one that is not a hinge or
            a slide (its state is more than one value), or ``spec`` has a sensor of the same
            spelling (the entry would then mean either).
    """
    added: set[str] = set()
    for entry in entries:
        if entry.quantity is None:
            continue
        joint = spec.joint(entry.target)
        if joint is None:
            raise ValueError(
                f"sensors: {entry.spelling!r}: the model has no joint named {entry.target!r}"
            )
        if joint.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            kind = joint.type.name.removeprefix("mjJNT_").lower()
            raise ValueError(
                f"sensors: {entry.spelling!r}: {entry.target!r} is a {kind} joint; joint "
                "quantities are read from hinge and slide joints only (name a sensor instead)"
            )
        if spec.sensor(entry.spelling) is not None:
            raise ValueError(
                f"sensors: {entry.spelling!r} names both a sensor of the model and the joint "
                f"quantity {entry.quantity} of {entry.target!r}; rename the sensor"
            )
        name = entry.sensor
        if name is None or name in added:
            continue
        spec.add_sensor(
            name=name,
            type=_SENSOR_OF[entry.quantity],
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=entry.target,
        )
        added.add(name)


def response_weights(
    model: mujoco.MjModel, entries: Sequence[ResponseEntry], axis: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The weights that make the response the mean of the entries.

    Args:
        model: the compiled model, with the added sensors.
        entries: the response's entries, each checked.
        axis: (3,) the unit vector a 3-D sensor is projected on, in the world frame.

    Returns:
        ``(sensor_weights, qacc_weights)``: (nsensordata,) weights on the sensor data and
        (nv,) weights on ``qacc``, all zero where the response names no ``qacc``.
    """
    sensor_weights = np.zeros(model.nsensordata)
    qacc_weights = np.zeros(model.nv)
    for entry in entries:
        if entry.quantity == "qacc":
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, entry.target)
            qacc_weights[model.jnt_dofadr[joint]] += 1.0 / len(entries)
            continue
        sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, entry.sensor)
        adr, dim = model.sensor_adr[sensor], model.sensor_dim[sensor]
        sensor_weights[adr : adr + dim] += (axis if dim == 3 else 1.0) / len(entries)
    return sensor_weights, qacc_weights


# A joint quantity's name and unit in a figure, for a hinge and for a slide joint.
_WORDS = {
    "qpos": ("angle", "position"),
    "qvel": ("rate", "velocity"),
    "qacc": ("angular acceleration", "acceleration"),
}
_UNITS = {"qpos": ("rad", "m"), "qvel": ("rad/s", "m/s"), "qacc": ("rad/s$^2$", "m/s$^2$")}


def response_label(model: mujoco.MjModel, entries: Sequence[ResponseEntry]) -> str:
    """A figure's label of the response the entries give (their mean), with its unit.

    ``"tip angular acceleration (rad/s$^2$)"`` for ``["qacc:tip"]``, ``"mean rate of hinge,
    hinge2 (rad/s)"`` for two joints' rates; a sensor has no unit the model states, so
    ``"sensor tip_angacc"`` (``"mean of sensors a, b"``) names it alone.
    """
    if any(entry.quantity is None for entry in entries):
        names = ", ".join(entry.spelling for entry in entries)
        return f"sensor {names}" if len(entries) == 1 else f"mean of sensors {names}"
    kinds = set()
    for entry in entries:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, entry.target)
        kinds.add((entry.quantity, int(model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE)))
    if len(kinds) > 1:  # a mean of different quantities or joint types
        return "response (mean of " + ", ".join(entry.spelling for entry in entries) + ")"
    ((quantity, slide),) = kinds
    assert quantity is not None
    word, unit = _WORDS[quantity][slide], _UNITS[quantity][slide]
    if len(entries) == 1:
        return f"{entries[0].target} {word} ({unit})"
    return f"mean {word} of {', '.join(entry.target for entry in entries)} ({unit})"
