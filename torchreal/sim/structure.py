"""A MuJoCo structure whose joint carries an unknown nonlinear element, and its free response."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal._progress import progress_bar
from torchreal.sim._engine import RolloutEngine
from torchreal.sim._options import number as _number
from torchreal.sim._remote import executor_slots, remote_chunk_size, run_chunks
from torchreal.sim._space import PiecewiseLinearSpace
from torchreal.sim._warp import simulate_warp
from torchreal.sim.elements import (
    UnknownKind,
    add_clamped_elements,
    element_name,
    segment_slopes,
    set_clamped_elements,
)
from torchreal.sim.errors import SimulationError

__all__ = ["Structure", "SimulationError"]

Bound = Callable[[NDArray[np.float64]], ArrayLike]

_INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def _available_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _full_inertia(model: mujoco.MjModel, data: mujoco.MjData) -> NDArray[np.float64]:
    """The dense (nv, nv) joint-space inertia matrix at ``data``'s configuration."""
    inertia = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, inertia)  # MuJoCo >= 4
    except TypeError:
        mujoco.mj_fullM(model, inertia, data.qM)
    return inertia


class Structure:
    """A structure modelled in MuJoCo, with an unknown odd nonlinear element at named joints.

    The unknown is a torque (a force, for slide joints) as an odd piecewise-linear function of the
    joint rate (``unknown="damping"``) or of the joint's deflection from ``springref``
    (``unknown="stiffness"``), through its values at ``knots``, flat past the last knot. MuJoCo
    computes it natively as clamped affine actuators (see :mod:`torchreal.sim.elements`), so every
    RK4 stage sees the exact torque and no Python runs per step. The same function acts at every
    joint in ``joints`` (the station's two alpha gimbals share one).

    The experiment: start from the model's initial state (or ``keyframe``), apply the open-loop
    ``prelude`` controls (an excitation, a slew), then record ``num_samples`` samples of the
    response every ``dt`` seconds with all the model's own actuators off. The response is the
    mean over ``sensors`` of each sensor's reading; a 3-D sensor (``frameangacc``,
    ``framelinacc``, ...) is projected on the first joint's axis in the world frame at the start.

    Args:
        spec: the MJCF as an ``mujoco.MjSpec``, an XML string, or a path to an XML file.
        joints: name or names of the hinge or slide joints that carry the unknown.
        sensors: names of the sensors that make the response.
        knots: (K,) positive, strictly increasing knot rates (rad/s or m/s) or deflections.
        lower: lower bound of the unknown, a function of the knot abscissa or a (K,) array;
            default 0 (a passive element).
        upper: upper bound, a function or a (K,) array; default unbounded.
        unknown: ``"damping"`` or ``"stiffness"``.
        prelude: (n_prelude, nu) controls for the model's own actuators, one row per sample
            interval ``dt`` (held over substeps), applied before the recording starts.
        duration: recording length in seconds.
        dt: sampling interval in seconds.
        substeps: integration steps per sample; the integration timestep is ``dt / substeps``.
        integrator: ``"RK4"`` (the default; see the convergence test), ``"Euler"``,
            ``"implicit"`` or ``"implicitfast"``.
        keyframe: name of a keyframe to start from instead of the model's reference state.
        structural_damping: keep the model's own joint damping; ``False`` zeroes it.
        nthread: MuJoCo threads for batches; default all CPUs this process may use.
        max_step_ratio: the largest allowed product of a segment's slope, the joint's inverse
            inertia and the timestep (RK4 is explicit in the unknown; see :meth:`step_ratio`);
            ``inf`` switches the check off.

    Raises:
        ValueError: a missing joint, sensor or keyframe, a joint that is not a hinge or slide,
            or an option out of range (``dt``, ``duration`` and ``max_step_ratio`` positive and
            finite, ``substeps`` and ``nthread`` positive integers, ...), naming the option.
        TypeError: an option of the wrong type, naming it.
    """

    def __init__(
        self,
        spec: mujoco.MjSpec | str | os.PathLike[str],
        *,
        joints: str | Sequence[str],
        sensors: Sequence[str],
        knots: ArrayLike,
        lower: Bound | ArrayLike | None = None,
        upper: Bound | ArrayLike | None = None,
        unknown: UnknownKind = "damping",
        prelude: ArrayLike | None = None,
        duration: float = 50.0,
        dt: float = 0.01,
        substeps: int = 1,
        integrator: str = "RK4",
        keyframe: str | None = None,
        structural_damping: bool = True,
        nthread: int | None = None,
        max_step_ratio: float = 1.0,
    ) -> None:
        spec = self._load_spec(spec)
        self.joints = (joints,) if isinstance(joints, str) else tuple(joints)
        self.sensors = (sensors,) if isinstance(sensors, str) else tuple(sensors)
        if not self.joints:
            raise ValueError("joints must name at least one joint")
        if not self.sensors:
            raise ValueError("sensors must name at least one sensor")
        if unknown not in ("damping", "stiffness"):
            raise ValueError(f"unknown must be 'damping' or 'stiffness', got {unknown!r}")
        if integrator not in _INTEGRATORS:
            raise ValueError(
                f"integrator must be one of {sorted(_INTEGRATORS)}, got {integrator!r}"
            )
        dt = _number("dt", dt)
        duration = _number("duration", duration)
        if duration < dt:
            raise ValueError(f"duration must be at least dt = {dt!r} s, received {duration!r}")
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        if nthread is not None and (
            isinstance(nthread, bool) or int(nthread) != nthread or nthread < 1
        ):
            raise ValueError(f"nthread must be a positive integer or None, received {nthread!r}")
        self.unknown: UnknownKind = unknown
        self.dt = dt
        self.substeps = int(substeps)
        self.num_samples = int(round(duration / dt))
        self.integrator = integrator
        # +inf switches the stability check off on purpose; NaN would do it by accident.
        self.max_step_ratio = _number("max_step_ratio", max_step_ratio, allow_inf=True)
        self.nthread = _available_cpus() if nthread is None else int(nthread)

        self._xml = spec.to_xml()  # before the unknown's elements: the structure itself
        self._base_nu = self._count_actuators(spec)
        knots = np.asarray(knots, dtype=np.float64)
        self.parameter_space = PiecewiseLinearSpace(
            knots,
            self._bound(lower, knots, 0.0, "lower"),
            self._bound(upper, knots, np.inf, "upper"),
        )
        self.knots = self.parameter_space.knots
        for joint in self.joints:
            add_clamped_elements(spec, joint, self.num_knots, unknown)
        self.mj_model = self._compile(spec, structural_damping)
        self._check_joints_and_sensors()
        self._element_ids = np.array(
            [
                [
                    self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, element_name(j, i, unknown))
                    for i in range(self.num_knots)
                ]
                for j in self.joints
            ]
        )
        self._references = np.array(
            [
                self.mj_model.qpos_spring[self.mj_model.jnt_qposadr[self._joint_id(j)]]
                for j in self.joints
            ]
        )
        self._initial_state, self._sensor_weights, self._inverse_inertia = self._initial_quantities(
            keyframe
        )
        self._prelude = self._check_prelude(prelude)
        self._engine: RolloutEngine | None = None

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_mjcf(
        cls,
        path: str | os.PathLike[str],
        *,
        joint: str | Sequence[str],
        sensors: Sequence[str],
        knots: ArrayLike,
        **options: Any,
    ) -> Structure:
        """Build a structure from an MJCF file; ``options`` are the constructor's keywords."""
        if not Path(path).is_file():
            raise FileNotFoundError(f"no MJCF file at {str(path)!r}")
        return cls(Path(path), joints=joint, sensors=sensors, knots=knots, **options)

    @staticmethod
    def _load_spec(spec: mujoco.MjSpec | str | os.PathLike[str]) -> mujoco.MjSpec:
        if isinstance(spec, mujoco.MjSpec):
            return (
                spec.copy() if hasattr(spec, "copy") else mujoco.MjSpec.from_string(spec.to_xml())
            )
        if isinstance(spec, str) and spec.lstrip().startswith("<"):
            return mujoco.MjSpec.from_string(spec)
        if isinstance(spec, (str, os.PathLike)):
            return mujoco.MjSpec.from_file(str(spec))
        raise TypeError(
            f"spec must be an MjSpec, an XML string or a path, got {type(spec).__name__}"
        )

    @staticmethod
    def _count_actuators(spec: mujoco.MjSpec) -> int:
        return int(spec.compile().nu)

    @staticmethod
    def _bound(
        bound: Bound | ArrayLike | None, knots: NDArray[np.float64], default: float, name: str
    ) -> NDArray[np.float64]:
        if bound is None:
            return np.full_like(knots, default)
        values = np.asarray(bound(knots) if callable(bound) else bound, dtype=np.float64)
        if values.shape != knots.shape:
            raise ValueError(
                f"{name} must give one value per knot {knots.shape}, got {values.shape}"
            )
        return values

    def _compile(self, spec: mujoco.MjSpec, structural_damping: bool) -> mujoco.MjModel:
        for name in self.joints:
            if spec.joint(name) is None:
                raise ValueError(f"joints: the model has no joint named {name!r}")
        for name in self.sensors:
            if spec.sensor(name) is None:
                raise ValueError(f"sensors: the model has no sensor named {name!r}")
        spec.option.integrator = _INTEGRATORS[self.integrator]
        spec.option.timestep = self.dt / self.substeps
        model = spec.compile()
        if not structural_damping:
            model.dof_damping[:] = 0.0
        return model

    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        return int(mujoco.mj_name2id(self.mj_model, kind, name))

    def _joint_id(self, name: str) -> int:
        return self._id(mujoco.mjtObj.mjOBJ_JOINT, name)

    def _check_joints_and_sensors(self) -> None:
        allowed = (mujoco.mjtJoint.mjJNT_HINGE.value, mujoco.mjtJoint.mjJNT_SLIDE.value)
        for name in self.joints:
            kind = int(self.mj_model.jnt_type[self._joint_id(name)])
            if kind not in allowed:
                raise ValueError(f"joints: {name!r} must be a hinge or slide joint, got {kind}")
        for name in self.sensors:
            dim = self.mj_model.sensor_dim[self._id(mujoco.mjtObj.mjOBJ_SENSOR, name)]
            if dim not in (1, 3):
                raise ValueError(f"sensors: {name!r} must be 1-D or 3-D, got dimension {dim}")

    def _initial_quantities(
        self, keyframe: str | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        model = self.mj_model
        data = mujoco.MjData(model)
        if keyframe is not None:
            key = self._id(mujoco.mjtObj.mjOBJ_KEY, keyframe)
            if key < 0:
                raise ValueError(f"keyframe: the model has no keyframe named {keyframe!r}")
            mujoco.mj_resetDataKeyframe(model, data, key)
        mujoco.mj_forward(model, data)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, state, spec)
        axis = data.xaxis[self._joint_id(self.joints[0])].copy()
        weights = np.zeros(model.nsensordata)
        for name in self.sensors:
            sensor = self._id(mujoco.mjtObj.mjOBJ_SENSOR, name)
            adr, dim = model.sensor_adr[sensor], model.sensor_dim[sensor]
            weights[adr : adr + dim] += (axis if dim == 3 else 1.0) / len(self.sensors)
        inverse = np.linalg.inv(_full_inertia(model, data))
        dofs = [model.jnt_dofadr[self._joint_id(j)] for j in self.joints]
        return state, weights, np.diag(inverse)[dofs]

    def _check_prelude(self, prelude: ArrayLike | None) -> NDArray[np.float64]:
        if prelude is None:
            return np.zeros((0, self._base_nu))
        prelude = np.asarray(prelude, dtype=np.float64)
        if prelude.ndim != 2 or prelude.shape[1] != self._base_nu:
            raise ValueError(
                f"prelude must be (n_prelude, {self._base_nu}) controls for the model's own "
                f"actuators, got shape {prelude.shape}"
            )
        if not np.all(np.isfinite(prelude)):
            raise ValueError("prelude must be finite")
        return prelude

    # -- properties ---------------------------------------------------------------------------

    @property
    def num_knots(self) -> int:
        """K, the number of knots."""
        return self.parameter_space.dim

    @property
    def prelude_samples(self) -> int:
        """Number of sample intervals the prelude lasts before the recording starts."""
        return int(self._prelude.shape[0])

    @property
    def time(self) -> NDArray[np.float64]:
        """(num_samples,) time of each response sample in s, from the start of the recording."""
        return self.dt * np.arange(self.num_samples, dtype=np.float64)

    @property
    def fingerprint(self) -> str:
        """A hash of everything that determines the responses: model, experiment, knots."""
        digest = hashlib.sha256(self._xml.encode())
        for array in (self.knots, self._prelude, self._sensor_weights, self._initial_state):
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(
            repr(
                (
                    self.joints,
                    self.unknown,
                    self.dt,
                    self.substeps,
                    self.num_samples,
                    self.integrator,
                    self.mj_model.dof_damping.tolist(),
                    mujoco.__version__,
                )
            ).encode()
        )
        return digest.hexdigest()

    def axis_labels(self) -> tuple[str, float, str]:
        """How figures label the unknown: (abscissa label, factor from SI to its unit, ordinate).

        For instance ``("root rate (rad/s)", 1.0, "damping torque (N m)")``.
        """
        joint = self._joint_id(self.joints[0])
        slide = self.mj_model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE
        name = self.joints[0] if len(self.joints) == 1 else "joint"
        length, load = ("m", "force (N)") if slide else ("rad", "torque (N m)")
        if self.unknown == "damping":
            return f"{name} rate ({length}/s)", 1.0, f"damping {load}"
        return f"{name} deflection ({length})", 1.0, f"stiffness {load}"

    # -- validation -----------------------------------------------------------------------------

    def step_ratio(self, torques: ArrayLike) -> NDArray[np.float64]:
        r"""How hard each pattern drives the explicit integrator, (N,).

        For damping, the largest segment slope s times the joint's inverse inertia and the
        timestep, :math:`|s| M^{-1}_{jj} h`: the RK4 step of :math:`\dot v = -s M^{-1}_{jj} v`
        is unstable past 2.785 and inaccurate well before. For stiffness, the same for the
        frequency, :math:`h \sqrt{|s| M^{-1}_{jj}}`.
        """
        slopes = np.abs(segment_slopes(self.knots, np.atleast_2d(torques))).max(axis=-1)
        ratio = slopes * self._inverse_inertia.max() * self.mj_model.opt.timestep
        if self.unknown == "stiffness":
            ratio = np.sqrt(slopes * self._inverse_inertia.max()) * self.mj_model.opt.timestep
        return np.asarray(ratio, dtype=np.float64)

    def validate(self, torques: ArrayLike) -> NDArray[np.float64]:
        """Check patterns before simulating them; return them as a float64 (N, K) array.

        Raises:
            ValueError: wrong shape, non-finite values, a negative value (negative damping or
                stiffness feeds energy in), a value outside the parameter space, or a segment so
                steep that the explicit integrator cannot follow it; the message names the pattern.
        """
        array = np.asarray(torques, dtype=np.float64)
        if array.ndim not in (1, 2) or array.shape[-1] != self.num_knots:
            raise ValueError(
                f"torques must be (N, {self.num_knots}) or ({self.num_knots},) values at the "
                f"knots, got shape {array.shape}"
            )
        array = np.atleast_2d(array)
        bad = ~np.all(np.isfinite(array), axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"torques: pattern {i} is not finite: {array[i]}")
        negative = np.any(array < 0, axis=1)
        if negative.any():
            i = int(np.argmax(negative))
            raise ValueError(
                f"torques: pattern {i} is negative {self.unknown} {array[i]} (it would feed "
                "energy into the structure)"
            )
        outside = ~self.parameter_space.contains(array)
        if outside.any():
            i = int(np.argmax(outside))
            raise ValueError(
                f"torques: pattern {i} {array[i]} lies outside the parameter space "
                f"[{self.parameter_space.lower}, {self.parameter_space.upper}]"
            )
        ratio = self.step_ratio(array)
        steep = ratio > self.max_step_ratio
        if steep.any():
            i = int(np.argmax(steep))
            raise ValueError(
                f"torques: pattern {i} {array[i]} has a segment too steep for the integrator "
                f"(step ratio {ratio[i]:.3g} > max_step_ratio {self.max_step_ratio:g}); "
                "use smaller substeps or a gentler curve"
            )
        return array

    # -- simulation -----------------------------------------------------------------------------

    def _control(self) -> NDArray[np.float64]:
        nstep = (self.prelude_samples + self.num_samples) * self.substeps
        control = np.zeros((nstep, self.mj_model.nu))
        held = np.repeat(self._prelude, self.substeps, axis=0)
        control[: held.shape[0], : self._base_nu] = held
        return control

    def _get_engine(self) -> RolloutEngine:
        if self._engine is None:
            rows = (self.prelude_samples + np.arange(self.num_samples)) * self.substeps
            self._engine = RolloutEngine(
                self.mj_model,
                self._initial_state,
                self._control(),
                rows,
                nthread=self.nthread,
                chunk_size=max(4 * self.nthread, 8),
            )
        return self._engine

    def configure(self, model: mujoco.MjModel, torques: NDArray[np.float64]) -> None:
        """Write one pattern's values at the knots (K,) into ``model``'s elements."""
        for ids, reference in zip(self._element_ids, self._references, strict=True):
            set_clamped_elements(model, ids, self.knots, torques, self.unknown, reference)

    def _simulate_chunk(self, torques: NDArray[np.float64], offset: int) -> NDArray[np.float64]:
        engine = self._get_engine()
        sensordata, time = engine.run(
            torques.shape[0], lambda model, i: self.configure(model, torques[i])
        )
        # A diverged MuJoCo simulation is reset and goes on: its clock jumps back.
        diverged = ~np.all(
            np.abs(time - engine.expected_time()) < 0.5 * self.mj_model.opt.timestep, 1
        )
        responses = sensordata @ self._sensor_weights
        diverged |= ~np.all(np.isfinite(responses), axis=1)
        if diverged.any():
            i = int(np.argmax(diverged))
            raise SimulationError(
                f"torques: the simulation of pattern {offset + i} {torques[i]} diverged"
            )
        return responses

    def simulate(
        self,
        torques: ArrayLike,
        *,
        executor: Executor | Any | None = None,
        chunk_size: int | None = None,
        on_chunk: Callable[[int, NDArray[np.float64]], None] | None = None,
        progress: bool = False,
        backend: str = "mujoco",
        device: str | None = None,
    ) -> NDArray[np.float64]:
        """Simulate the experiment for each pattern of the unknown.

        Args:
            torques: (N, K) or (K,) values of the unknown at the knots (N m for a hinge's torque).
            executor: where to simulate: None for this process (``nthread`` MuJoCo threads), a
                ``distributed.Client`` or its ``get_executor()`` (the structure is sent once to
                every worker), or any ``concurrent.futures`` executor. Each task simulates a
                chunk of patterns on one MuJoCo thread; the workers need torchreal installed.
            chunk_size: patterns per task on an executor; default about two tasks per worker
                thread, at most 64. The responses do not depend on it.
            on_chunk: ``on_chunk(offset, responses)`` is called with each chunk's (n, T)
                responses, patterns ``offset`` to ``offset + n``, as it completes (on an executor,
                in completion order), so the caller can keep what is done.
            progress: show a progress bar with rate and ETA.
            backend: ``"mujoco"`` (MuJoCo's rollouts on the CPU, float64) or ``"warp"``: all N
                patterns as the worlds of one MuJoCo Warp batch on ``device`` (float32; the
                ``warp`` extra), within a relative error of 2e-3 of this engine on the station
                (``tests/sim/test_warp.py``).
            device: the warp device for ``backend="warp"`` (default the first CUDA device,
                else warp's CPU device).

        Returns:
            float64 (N, num_samples) responses, or (num_samples,) for a (K,) input: for the
            station, the angular acceleration of the solar panels about the gimbal axis in rad/s^2,
            sample k at time k dt after the gimbal servo is switched off. They are bit-identical
            whatever the executor, its worker count or the chunking.

        Raises:
            ValueError: the patterns fail :meth:`validate`, ``chunk_size`` is not positive, an
                unknown ``backend``, or an executor with ``backend="warp"``.
            SimulationError: a simulation diverged; the message names the pattern.
            ImportError, RuntimeError: ``backend="warp"`` without its packages or its device.
        """
        array = self.validate(torques)
        single = np.ndim(torques) == 1
        if chunk_size is not None and (
            isinstance(chunk_size, bool) or int(chunk_size) != chunk_size or chunk_size < 1
        ):
            raise ValueError(f"chunk_size must be a positive integer, received {chunk_size!r}")
        if backend not in ("mujoco", "warp"):
            raise ValueError(f"backend must be 'mujoco' or 'warp', received {backend!r}")
        if backend == "warp":
            if executor is not None:
                raise ValueError("backend='warp' runs one batch on one device: give no executor")
            responses = simulate_warp(self, array, device=device)
            if on_chunk is not None:
                on_chunk(0, responses)
            return responses[0] if single else responses
        out = np.empty((array.shape[0], self.num_samples))
        bar = progress_bar(progress, total=array.shape[0], desc="simulate")

        def done(start: int, block: NDArray[np.float64]) -> None:
            out[start : start + block.shape[0]] = block
            bar.update(block.shape[0])
            if on_chunk is not None:
                on_chunk(start, block)

        try:
            if executor is None:
                chunk = self._get_engine().chunk_size
                for start in range(0, array.shape[0], chunk):
                    done(start, self._simulate_chunk(array[start : start + chunk], start))
            else:
                chunk = chunk_size or remote_chunk_size(array.shape[0], executor_slots(executor))
                run_chunks(self, array, executor, int(chunk), done)
        finally:
            bar.close()
        return out[0] if single else out

    # -- lifecycle ------------------------------------------------------------------------------

    def detached(self, *, nthread: int | None = None) -> Structure:
        """A copy sharing the compiled model but not the rollout buffers, for another thread.

        Args:
            nthread: its MuJoCo threads; default this structure's.
        """
        twin = object.__new__(type(self))
        twin.__dict__.update(self.__getstate__())
        if nthread is not None:
            twin.nthread = int(nthread)
        return twin

    def close(self) -> None:
        """Release the MuJoCo thread pool and the rollout buffers (they are rebuilt on demand)."""
        if self._engine is not None:
            self._engine.close()
            self._engine = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_engine"] = None  # thread pools and buffers do not travel
        return state

    def __del__(self) -> None:
        engine = getattr(self, "_engine", None)
        if engine is not None:
            engine.close()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(joints={self.joints}, unknown={self.unknown!r}, "
            f"knots={self.knots}, dt={self.dt}, num_samples={self.num_samples})"
        )
