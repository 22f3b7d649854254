"""Batched rollouts on MuJoCo Warp: every pattern of the unknown is one world of one batch.

The experiment of a :class:`~torchreal.sim.plan.SimulationPlan` (its model's initial full physics
state, open-loop controls, recorded rows and sensor weights), stepped by ``mujoco_warp`` on a
CUDA device or on warp's CPU device. The patterns differ only in the model fields that
:meth:`SimulationPlan.configure` writes (the clamp actuators' ``actuator_biasprm`` and
``actuator_forcerange``), so those fields get a leading batch dimension of N
(``mujoco_warp.put_model(..., batch_sizes=...)``) and world n reads row n.

MuJoCo Warp computes in float32: responses agree with the float64 CPU engine to a relative error
(max |warp - cpu| / max |cpu|) of about 1e-5 on the cantilever and up to 1e-3 on the station,
whose slew amplifies rounding (``tests/sim/test_warp.py`` gives the measured figures).

Divergence: MuJoCo resets a simulation whose ``qpos``, ``qvel`` or ``qacc`` is NaN or exceeds
``mjMAXVAL`` in magnitude, and the CPU engine detects the reset from the clock;
MuJoCo Warp never resets, so here the same test is applied on the device after every step.

The optional dependencies are imported when a function runs, never at import time, so that
``torchreal.sim`` works without them (``pip install torchreal[warp]``).
"""

import copy
import dataclasses
import functools
import importlib
from types import ModuleType
from typing import Any, no_type_check

import mujoco
import numpy as np
from numpy.typing import NDArray

from torchreal.sim.errors import SimulationError
from torchreal.sim.plan import SimulationPlan

# No ``from __future__ import annotations`` here: warp reads the kernels' annotations as objects,
# and ``wp`` is a local of ``_kernels``, not a module global.

__all__ = ["simulate_warp", "warp_available"]

_INSTALL_HINT = "pip install torchreal[warp]"

_PATTERN_FIELDS = ("actuator_biasprm", "actuator_forcerange")
"""The model fields ``SimulationPlan.configure`` writes (``set_clamped_elements``)."""

_MAX_VALUE = float(getattr(mujoco, "mjMAXVAL", 1e10))
"""MuJoCo's bound on a sane ``qpos``, ``qvel`` or ``qacc`` entry; past it MuJoCo resets."""


def _import_warp() -> tuple[ModuleType, ModuleType]:
    """``(warp, mujoco_warp)``, or an ImportError that names the optional extra."""
    try:
        wp = importlib.import_module("warp")
        mjw = importlib.import_module("mujoco_warp")
    except ImportError as error:
        raise ImportError(
            f"the MuJoCo Warp backend needs the packages warp-lang and mujoco-warp "
            f"({error}); install them with `{_INSTALL_HINT}`"
        ) from error
    return wp, mjw


def _resolve_device(wp: ModuleType, device: str | None) -> Any:
    """The warp device to run on: ``device``, or the first CUDA device, else warp's CPU."""
    wp.init()
    if device is None:
        if wp.is_cuda_available():
            return wp.get_device("cuda:0")
        if wp.is_cpu_available():
            return wp.get_device("cpu")
        raise RuntimeError(
            "MuJoCo Warp cannot run here: warp finds no CUDA device and its CPU device is not "
            "available in this warp build"
        )
    if not isinstance(device, str):
        raise TypeError(f"device must be a string such as 'cuda:0' or 'cpu', got {device!r}")
    if device.startswith("cuda") and not wp.is_cuda_available():
        raise RuntimeError(
            f"device {device!r}: warp finds no CUDA device (no NVIDIA driver or GPU); "
            "pass device='cpu' to run on warp's CPU device, far slower"
        )
    if device == "cpu" and not wp.is_cpu_available():
        raise RuntimeError("device 'cpu': warp's CPU device is not available in this warp build")
    try:
        return wp.get_device(device)
    except (RuntimeError, ValueError) as error:
        raise RuntimeError(f"device {device!r}: warp cannot use it ({error})") from error


def warp_available(device: str | None = None) -> tuple[bool, str]:
    """Whether :func:`simulate_warp` can run here on ``device``, and why (for test skips).

    Args:
        device: a warp device (``"cuda:0"``, ``"cpu"``); default the one :func:`simulate_warp`
            would pick, the first CUDA device or else warp's CPU device.

    Returns:
        ``(available, reason)``: the packages' versions and the device, or why not.
    """
    try:
        wp, mjw = _import_warp()
        resolved = _resolve_device(wp, device)
    except (ImportError, RuntimeError, TypeError) as error:
        return False, str(error)
    return True, f"mujoco_warp {mjw.__version__}, warp {wp.__version__} on {resolved}"


@functools.cache
def _kernels(wp: ModuleType) -> tuple[Any, Any, Any]:
    """The three small kernels that run around each ``mujoco_warp.step``.

    Each reads the step index from a one-element device array instead of an argument, so that
    one captured CUDA graph of a step serves every step.
    """

    @wp.kernel(module="unique", enable_backward=False)
    @no_type_check  # warp kernel annotations are warp types, not Python ones
    def set_ctrl(
        step: wp.array(dtype=wp.int32),
        control: wp.array2d(dtype=wp.float32),
        ctrl: wp.array2d(dtype=wp.float32),
    ):
        world, u = wp.tid()
        ctrl[world, u] = control[step[0], u]

    @wp.kernel(module="unique", enable_backward=False)
    @no_type_check
    def record(
        step: wp.array(dtype=wp.int32),
        sample_of_step: wp.array(dtype=wp.int32),
        weights: wp.array(dtype=wp.float64),
        sensordata: wp.array2d(dtype=wp.float32),
        qpos: wp.array2d(dtype=wp.float32),
        qvel: wp.array2d(dtype=wp.float32),
        qacc: wp.array2d(dtype=wp.float32),
        max_value: wp.float32,
        responses: wp.array2d(dtype=wp.float64),
        diverged: wp.array(dtype=wp.int32),
    ):
        world = wp.tid()
        k = sample_of_step[step[0]]
        if k >= 0:
            total = wp.float64(0.0)
            for i in range(sensordata.shape[1]):
                total += weights[i] * wp.float64(sensordata[world, i])
            responses[world, k] = total
        bad = diverged[world]
        for i in range(qpos.shape[1]):
            x = qpos[world, i]
            if wp.isnan(x) or wp.abs(x) > max_value:
                bad = 1
        for i in range(qvel.shape[1]):
            v = qvel[world, i]
            a = qacc[world, i]
            if wp.isnan(v) or wp.abs(v) > max_value or wp.isnan(a) or wp.abs(a) > max_value:
                bad = 1
        diverged[world] = bad

    @wp.kernel(module="unique", enable_backward=False)
    @no_type_check
    def advance(step: wp.array(dtype=wp.int32)):
        step[0] = step[0] + 1

    return set_ctrl, record, advance


def _batched_fields(
    plan: SimulationPlan, template: mujoco.MjModel, mjw: ModuleType, torques: NDArray[np.float64]
) -> tuple[str, ...]:
    """The model fields that differ from pattern to pattern, checked batchable in MuJoCo Warp.

    Besides the fields known to be written (``_PATTERN_FIELDS``), any other field of
    ``mujoco_warp.Model`` that a second, different pattern changes is found here, so that a
    change to ``SimulationPlan.configure`` cannot silently leave a world with another's value.
    """
    probe = copy.copy(template)
    plan.configure(probe, 2.0 * torques[0] + 1.0 + np.arange(torques.shape[1]))
    specs = {f.name: f.type for f in dataclasses.fields(mjw.Model)}
    changed = set(_PATTERN_FIELDS)
    for name, spec in specs.items():
        if not isinstance(getattr(template, name, None), np.ndarray) or not hasattr(spec, "shape"):
            continue
        if not np.array_equal(getattr(template, name), getattr(probe, name)):
            changed.add(name)
    for name in sorted(changed):
        shape = getattr(specs.get(name), "shape", ())
        if not shape or shape[0] != "*":
            raise NotImplementedError(
                f"SimulationPlan.configure writes the model field {name!r}, which MuJoCo Warp "
                "cannot hold per world; the warp backend cannot simulate these patterns"
            )
    return tuple(sorted(changed))


def _put_patterns(
    plan: SimulationPlan,
    template: mujoco.MjModel,
    model: Any,
    fields: tuple[str, ...],
    torques: NDArray[np.float64],
) -> None:
    """Write each pattern's ``fields`` into world n's row of the batched device ``model``."""
    values = {
        name: np.empty((torques.shape[0],) + getattr(template, name).shape) for name in fields
    }
    scratch = copy.copy(template)
    for n, pattern in enumerate(torques):
        plan.configure(scratch, pattern)
        for name in fields:
            values[name][n] = getattr(scratch, name)
    for name in fields:
        target = getattr(model, name)
        current = target.numpy()
        # put_model copies these fields as they are; a transformed one cannot be written raw.
        if not np.array_equal(
            current[0].reshape(-1), getattr(template, name).astype(current.dtype).reshape(-1)
        ):
            raise NotImplementedError(
                f"mujoco_warp.put_model transforms the model field {name!r}; the warp backend "
                "cannot write it per world"
            )
        target.assign(values[name].reshape(current.shape).astype(current.dtype))


def simulate_warp(
    plan: SimulationPlan, torques: NDArray[np.float64], *, device: str | None = None
) -> NDArray[np.float64]:
    """Simulate ``plan``'s experiment for every pattern on MuJoCo Warp.

    All N patterns are the N worlds of one batch: the model is put on the device once, with the
    fields that :meth:`SimulationPlan.configure` writes batched over worlds, then stepped
    ``nstep`` times (one CUDA graph per step on a GPU). Sample k is world n's weighted sensor
    data at the step ``plan.rows[k]``, as the CPU engine keeps it.

    Args:
        plan: the experiment; it is not modified.
        torques: (N, K) values of the unknown at the knots, already checked by
            :meth:`Structure.validate <torchreal.sim.Structure.validate>`.
        device: a warp device, ``"cuda:0"`` or ``"cpu"``; default the first CUDA device, else
            warp's CPU device (correct but slow: it runs the worlds one after another).

    Returns:
        float64 (N, num_samples) responses, in the units of
        :meth:`Structure.simulate <torchreal.sim.Structure.simulate>`; computed in float32 (see
        the module's note on accuracy).

    Raises:
        ImportError: warp-lang or mujoco-warp is missing (``pip install torchreal[warp]``).
        RuntimeError: ``device`` names CUDA and there is none, or warp cannot use it.
        NotImplementedError: the model uses a feature MuJoCo Warp lacks, the patterns
            change a model field that it cannot hold per world, or the response names
            ``qacc:JOINT``.
        SimulationError: a simulation diverged; the message names the pattern.
    """
    if plan.records_qacc:
        raise NotImplementedError(
            "the warp backend records sensors (qpos:JOINT and qvel:JOINT among them) but not "
            "qacc:JOINT, which no MuJoCo sensor reads; simulate it with backend='mujoco'"
        )
    wp, mjw = _import_warp()
    nworld = torques.shape[0]
    warp_device = _resolve_device(wp, device)

    template = copy.copy(plan.model)
    # Configured with the largest pattern, not left with placeholders: put_model derives flags
    # from the actuators (any nonzero affine bias), and these must hold for every world.
    plan.configure(template, torques[int(np.argmax(np.abs(torques).sum(axis=1)))])
    fields = _batched_fields(plan, template, mjw, torques)

    signature = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
    if mujoco.mj_stateSize(template, mujoco.mjtState.mjSTATE_PLUGIN.value):
        raise NotImplementedError(
            "MuJoCo Warp supports no plugins, and this model has plugin state"
        )
    signature &= ~mujoco.mjtState.mjSTATE_PLUGIN.value  # empty, and mujoco_warp has no such bit

    nstep = plan.nstep
    sample_of_step = np.full(nstep, -1, dtype=np.int32)
    sample_of_step[plan.rows] = np.arange(plan.num_samples, dtype=np.int32)

    set_ctrl, record, advance = _kernels(wp)
    nu = plan.model.nu
    with wp.ScopedDevice(warp_device):
        model = mjw.put_model(template, batch_sizes=dict.fromkeys(fields, nworld))
        _put_patterns(plan, template, model, fields, torques)
        data = mjw.make_data(template, nworld=nworld)
        state = np.tile(plan.initial_state, (nworld, 1)).astype(np.float32)
        mjw.set_state(model, data, wp.array(state, dtype=wp.float32), signature)

        step = wp.zeros(1, dtype=wp.int32)
        control_d = wp.array(plan.control.astype(np.float32), dtype=wp.float32)
        sample_d = wp.array(sample_of_step, dtype=wp.int32)
        # A writable copy: the plan's arrays are read-only, and warp may wrap a host array.
        weights_d = wp.array(np.array(plan.sensor_weights), dtype=wp.float64)
        responses = wp.zeros((nworld, plan.num_samples), dtype=wp.float64)
        diverged = wp.zeros(nworld, dtype=wp.int32)

        def one_step(batch: Any) -> None:
            if nu:
                wp.launch(set_ctrl, dim=(batch.nworld, nu), inputs=[step, control_d, batch.ctrl])
            mjw.step(model, batch)
            wp.launch(
                record,
                dim=batch.nworld,
                inputs=[
                    step,
                    sample_d,
                    weights_d,
                    batch.sensordata,
                    batch.qpos,
                    batch.qvel,
                    batch.qacc,
                    wp.float32(_MAX_VALUE),
                    responses,
                    diverged,
                ],
            )
            wp.launch(advance, dim=1, inputs=[step])

        if warp_device.is_cuda:
            # A step of a one-world batch loads every kernel before the capture; then the
            # counter and the flags it touched start afresh.
            one_step(mjw.make_data(template, nworld=1))
            step.zero_()
            diverged.zero_()
            responses.zero_()
            with wp.ScopedCapture() as capture:
                one_step(data)
            for _ in range(nstep):
                wp.capture_launch(capture.graph)
        else:
            for _ in range(nstep):
                one_step(data)
        out = responses.numpy().copy()  # a CPU array's view would outlive its buffer
        bad = diverged.numpy().astype(bool)

    bad |= ~np.all(np.isfinite(out), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise SimulationError(f"torques: the simulation of pattern {i} {torques[i]} diverged")
    return out
