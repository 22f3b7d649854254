"""A MuJoCo structure whose joint carries an unknown nonlinear element, and its free response."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.sim import _build, _perturb, _release, _response
from torchreal.sim._backends import simulate_plan
from torchreal.sim._build import INTEGRATORS, Bound
from torchreal.sim._engine import RolloutEngine
from torchreal.sim._options import number as _number
from torchreal.sim._space import PiecewiseLinearSpace
from torchreal.sim.curves import UnknownCurve, curves_from_options
from torchreal.sim.elements import UnknownKind, add_clamped_elements, segment_slopes
from torchreal.sim.errors import SimulationError
from torchreal.sim.plan import PlanCurve, SimulationPlan

__all__ = ["MAX_STEPS", "MAX_THREADS", "Structure", "SimulationError"]

MAX_STEPS = 2**24
"""The most integration steps a record may take (the open-loop controls hold one row each)."""

MAX_THREADS = 1024
"""The most MuJoCo threads a structure takes (each holds a model copy and four rollout rows)."""


def _curves(
    unknown: Any,
    knots: ArrayLike | None,
    lower: Bound | ArrayLike | None,
    upper: Bound | ArrayLike | None,
    joints: tuple[str, ...],
) -> tuple[UnknownCurve, ...]:
    """The unknown's curves, their knots and bounds as arrays and their joints named."""
    if isinstance(unknown, str):
        if unknown not in ("damping", "stiffness"):
            raise ValueError(f"unknown must be 'damping' or 'stiffness', got {unknown!r}")
        if knots is None:
            raise ValueError("knots must be given for an unknown of one curve")
        items = [UnknownCurve(unknown, knots, lower, upper)]  # type: ignore[arg-type]
    else:
        if not isinstance(unknown, Sequence) or isinstance(unknown, bytes):
            raise TypeError(
                f"unknown must be 'damping', 'stiffness' or a list of curves, got {unknown!r}"
            )
        options = (("knots", knots), ("lower", lower), ("upper", upper))
        given = [name for name, value in options if value is not None]
        if given:
            raise ValueError(
                "an unknown of several curves takes its knots and bounds from each curve; "
                f"do not give {given} beside it"
            )
        items = curves_from_options(unknown)
    resolved = []
    seen: set[tuple[str, str]] = set()
    for i, curve in enumerate(items):
        where = "" if isinstance(unknown, str) else f"unknown[{i}]."
        array = np.asarray(curve.knots, dtype=np.float64)
        if array.ndim != 1 or array.size == 0:
            raise ValueError(f"{where}knots must be a non-empty 1-D array, got shape {array.shape}")
        curve_joints = curve.joints or joints
        for joint in curve_joints:
            if (curve.kind, joint) in seen:
                raise ValueError(
                    f"{where}joints: joint {joint!r} carries two {curve.kind} curves; give "
                    "each joint at most one curve of each kind"
                )
            seen.add((curve.kind, joint))
        resolved.append(
            UnknownCurve(
                kind=curve.kind,
                knots=array,
                lower=_build.bound_values(curve.lower, array, 0.0, f"{where}lower"),
                upper=_build.bound_values(curve.upper, array, np.inf, f"{where}upper"),
                joints=tuple(curve_joints),
            )
        )
    return tuple(resolved)


class Structure:
    """A structure modelled in MuJoCo, with an unknown odd nonlinear element at named joints.

    The unknown is a torque (a force, for slide joints) as an odd piecewise-linear function of the
    joint rate (``unknown="damping"``) or of the joint's deflection from ``springref``
    (``unknown="stiffness"``), through its values at ``knots``, flat past the last knot. MuJoCo
    computes it natively as clamped affine actuators (see :mod:`torchreal.sim.elements`), so every
    RK4 stage sees the exact torque and no Python runs per step. The same function acts at every
    joint in ``joints`` (the station's two alpha gimbals share one).

    The unknown may also be several curves, ``unknown=[UnknownCurve(...), ...]`` (or the
    mappings of a config): a joint's stiffness and its damping, say, each with its own knots
    and bounds, at the structure's ``joints`` or its own (:mod:`torchreal.sim.curves`). A
    pattern is then their knot values end to end, :attr:`parameter_space` their product
    (``sizes``), :attr:`knots` their abscissae in the same order, and ``knots``, ``lower`` and
    ``upper`` are not given.

    The experiment: start from the model's reference configuration at rest (or ``keyframe``, or
    the joint values of ``initial``), apply the open-loop ``prelude`` controls (an excitation, a
    slew), then record ``num_samples`` samples of the response every ``dt`` seconds with all the
    model's own actuators off. The response is the mean over ``sensors`` of each entry's
    reading: a sensor of the model, a 3-D one (``frameangacc``, ``framelinacc``, ...) projected on
    the first joint's axis in the world frame at the start, or a joint quantity ``"qpos:JOINT"``,
    ``"qvel:JOINT"`` or ``"qacc:JOINT"`` read from MuJoCo's state, so that a model without
    sensors or keyframes is used as it is (:mod:`torchreal.sim._response`,
    :mod:`torchreal.sim._release`). :meth:`check_release` refuses a structure that does not
    move once released.

    The structure builds its experiment once, as :attr:`plan` (a frozen
    :class:`~torchreal.sim.plan.SimulationPlan`: the compiled model, initial state, controls,
    recorded steps, sensor weights and the unknown's elements), and every backend of
    :meth:`simulate` simulates that plan.

    Args:
        spec: the MJCF as an ``mujoco.MjSpec``, an XML string, or a path to an XML file.
        joints: name or names of the hinge or slide joints that carry the unknown.
        sensors: the entries whose mean is the response: names of the model's sensors, or
            joint quantities ``"qpos:JOINT"`` (rad or m), ``"qvel:JOINT"`` (rad/s or m/s),
            ``"qacc:JOINT"`` (rad/s^2 or m/s^2) of hinge or slide joints.
        knots: (K,) positive, strictly increasing knot rates (rad/s or m/s) or deflections.
        lower: lower bound of the unknown, a function of the knot abscissa or a (K,) array;
            default 0 (a passive element).
        upper: upper bound, a function or a (K,) array; default unbounded.
        unknown: ``"damping"`` or ``"stiffness"``, or a list of curves
            (:class:`~torchreal.sim.curves.UnknownCurve` or mappings with its fields), each
            with its own knots and bounds; ``knots``, ``lower`` and ``upper`` are then None.
        prelude: (n_prelude, nu) controls for the model's own actuators, one row per sample
            interval ``dt`` (held over substeps), applied before the recording starts.
        duration: recording length in seconds.
        dt: sampling interval in seconds.
        substeps: integration steps per sample; the integration timestep is ``dt / substeps``.
        integrator: ``"RK4"`` (the default; see the convergence test), ``"Euler"``,
            ``"implicit"`` or ``"implicitfast"``.
        keyframe: name of a keyframe to start from instead of the model's reference state.
        initial: the start by joint name instead, ``{"qpos": {JOINT: value}, "qvel": {JOINT:
            value}}`` in MuJoCo's joint coordinates (rad or m; rad/s or m/s); the joints it
            does not name keep their reference position ``qpos0``, at rest. Hinge and slide
            joints only; not with ``keyframe``.
        structural_damping: keep the model's own joint damping; ``False`` zeroes it.
        nthread: MuJoCo threads for batches; default all CPUs this process may use.
        max_step_ratio: the largest allowed product of a segment's slope, the joint's inverse
            inertia and the timestep (RK4 is explicit in the unknown; see :meth:`step_ratio`);
            ``inf`` switches the check off.

    Raises:
        ValueError: a missing joint, sensor or keyframe, a joint that is not a hinge or slide,
            ``keyframe`` and ``initial`` both given, an ``initial`` value that is not finite or
            lies outside its joint's range, or an option out of range (``dt``, ``duration``
            and ``max_step_ratio`` positive and finite, ``substeps`` a positive integer,
            ``nthread`` one in [1, ``MAX_THREADS``], ...), naming the option.
        TypeError: an option of the wrong type, naming it.
    """

    def __init__(
        self,
        spec: mujoco.MjSpec | str | os.PathLike[str],
        *,
        joints: str | Sequence[str],
        sensors: Sequence[str],
        knots: ArrayLike | None = None,
        lower: Bound | ArrayLike | None = None,
        upper: Bound | ArrayLike | None = None,
        unknown: UnknownKind | Sequence[UnknownCurve | Mapping[str, Any]] = "damping",
        prelude: ArrayLike | None = None,
        duration: float = 50.0,
        dt: float = 0.01,
        substeps: int = 1,
        integrator: str = "RK4",
        keyframe: str | None = None,
        initial: Mapping[str, Mapping[str, float]] | None = None,
        structural_damping: bool = True,
        nthread: int | None = None,
        max_step_ratio: float = 1.0,
    ) -> None:
        spec = _build.load_spec(spec)
        self.joints = (joints,) if isinstance(joints, str) else tuple(joints)
        self.sensors = (sensors,) if isinstance(sensors, str) else tuple(sensors)
        if not self.joints:
            raise ValueError("joints must name at least one joint")
        if not self.sensors:
            raise ValueError("sensors must name at least one sensor")
        entries = _response.parse_response(self.sensors)
        curves = _curves(unknown, knots, lower, upper, self.joints)
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got {integrator!r}")
        dt = _number("dt", dt)
        duration = _number("duration", duration)
        if duration < dt:
            raise ValueError(f"duration must be at least dt = {dt!r} s, received {duration!r}")
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        if nthread is not None and (
            isinstance(nthread, bool) or int(nthread) != nthread or not 1 <= nthread <= MAX_THREADS
        ):
            raise ValueError(
                f"nthread must be an integer in [1, {MAX_THREADS}] or None, received {nthread!r}"
            )
        self.curves: tuple[UnknownCurve, ...] = curves
        self.unknown: UnknownKind | tuple[UnknownKind, ...] = (
            curves[0].kind if len(curves) == 1 else tuple(c.kind for c in curves)
        )
        self.dt = dt
        self.substeps = int(substeps)
        self.num_samples = int(round(duration / dt))
        if self.num_samples * self.substeps > MAX_STEPS:
            raise ValueError(
                f"duration / dt * substeps = {self.num_samples * self.substeps} steps per "
                f"record (duration {duration!r} s, dt {dt!r} s), more than {MAX_STEPS}: a "
                "record that long does not fit in memory; shorten the duration or raise dt"
            )
        self.integrator = integrator
        # +inf switches the stability check off on purpose; NaN would do it by accident.
        self.max_step_ratio = _number("max_step_ratio", max_step_ratio, allow_inf=True)
        self.nthread = _build.available_cpus() if nthread is None else int(nthread)

        self._xml = spec.to_xml()  # before the unknown's elements: the structure itself
        own_actuators = int(spec.compile().nu)
        self.parameter_space = PiecewiseLinearSpace(
            np.concatenate([np.asarray(c.knots, dtype=np.float64) for c in curves]),
            np.concatenate([np.asarray(c.lower, dtype=np.float64) for c in curves]),
            np.concatenate([np.asarray(c.upper, dtype=np.float64) for c in curves]),
            sizes=[np.size(c.knots) for c in curves],
        )
        self.knots = self.parameter_space.knots
        all_joints = tuple(dict.fromkeys(j for c in curves for j in (c.joints or ())))
        for name in all_joints:
            if spec.joint(name) is None:
                raise ValueError(f"joints: the model has no joint named {name!r}")
        for curve in curves:
            for joint in curve.joints or ():
                add_clamped_elements(spec, joint, np.size(curve.knots), curve.kind)
        _response.add_joint_sensors(spec, entries)
        sensor_names = [entry.sensor for entry in entries if entry.sensor is not None]
        self.mj_model = _build.compile_model(
            spec,
            joints=self.joints,
            sensors=sensor_names,
            integrator=integrator,
            timestep=self.dt / self.substeps,
            structural_damping=structural_damping,
        )
        _build.check_joints_and_sensors(
            self.mj_model, tuple(dict.fromkeys(self.joints + all_joints)), sensor_names
        )
        release = _release.release_data(self.mj_model, keyframe=keyframe, initial=initial)
        initial_state, axis, _ = _build.initial_quantities(self.mj_model, release, self.joints)
        # Each curve's joints' inverse inertia, for its step ratio.
        self._curve_inverse_inertia = tuple(
            _build.initial_quantities(self.mj_model, release, c.joints or ())[2] for c in curves
        )
        plan_curves = []
        for curve, part in zip(curves, self.parameter_space.segments, strict=True):
            joints = curve.joints or ()
            plan_curves.append(
                PlanCurve(
                    kind=curve.kind,
                    knots=self.knots[part],
                    element_ids=_build.element_ids(
                        self.mj_model, joints, part.stop - part.start, curve.kind
                    ),
                    references=_build.spring_references(self.mj_model, joints),
                    start=part.start,
                )
            )
        sensor_weights, qacc_weights = _response.response_weights(self.mj_model, entries, axis)
        self._quantities = tuple(e.spelling for e in entries if e.quantity is not None)
        self._response_label = _response.response_label(self.mj_model, entries)
        self._prelude = _build.check_prelude(prelude, own_actuators)
        self.plan = SimulationPlan.build(
            self.mj_model,
            initial_state=initial_state,
            prelude=self._prelude,
            substeps=self.substeps,
            num_samples=self.num_samples,
            sensor_weights=sensor_weights,
            curves=tuple(plan_curves),
            qacc_weights=qacc_weights,
        )
        self._engine: RolloutEngine | None = None
        # (release, stiffness, joints) of a perturbed twin; None for the structure as built.
        self._perturbation: tuple[float, float, tuple[str, ...]] | None = None
        self._rest: NDArray[np.float64] | None = None
        # The actuators whose prelude controls are the excitation a release amplitude scales.
        self._excitation: tuple[int, ...] = ()

    @classmethod
    def from_mjcf(
        cls,
        path: str | os.PathLike[str],
        *,
        joint: str | Sequence[str],
        sensors: Sequence[str],
        knots: ArrayLike | None = None,
        **options: Any,
    ) -> Structure:
        """Build a structure from an MJCF file; ``options`` are the constructor's keywords."""
        if not Path(path).is_file():
            raise FileNotFoundError(f"no MJCF file at {str(path)!r}")
        return cls(Path(path), joints=joint, sensors=sensors, knots=knots, **options)

    def _joint_id(self, name: str) -> int:
        return _build.object_id(self.mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)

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
        plan = self.plan
        for array in (self.knots, self._prelude, plan.sensor_weights, plan.initial_state):
            digest.update(np.ascontiguousarray(array).tobytes())
        # "qpos:J" and "qvel:J" add a sensor at the same place with the same weight: their
        # spellings tell the two apart. Without joint quantities the digest is as before.
        if self._quantities:
            digest.update(repr(self._quantities).encode())
            digest.update(np.ascontiguousarray(plan.qacc_weights).tobytes())
        # A perturbed twin simulates another experiment from the same MJCF.
        perturbation = getattr(self, "_perturbation", None)
        if perturbation is not None:
            digest.update(repr(perturbation).encode())
        # One curve at the structure's joints hashes as before the unknown could be several.
        if len(self.curves) > 1 or self.curves[0].joints != self.joints:
            layout = [(c.kind, c.joints, np.size(c.knots)) for c in self.curves]
            digest.update(repr(layout).encode())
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

    def _curve(self, index: int | None) -> UnknownCurve:
        if index is None:
            if len(self.curves) > 1:
                raise ValueError(
                    f"the unknown holds {len(self.curves)} curves; say which with index="
                )
            index = 0
        if not 0 <= index < len(self.curves):
            raise ValueError(f"index must be in [0, {len(self.curves)}), received {index!r}")
        return self.curves[index]

    def axis_labels(self, index: int | None = None) -> tuple[str, float, str]:
        """How figures label the unknown: (abscissa label, factor from SI to its unit, ordinate).

        For instance ``("root rate (rad/s)", 1.0, "damping torque (N m)")``.

        Args:
            index: which curve, for an unknown of several (required there).
        """
        curve = self._curve(index)
        abscissa, value = self.units(index)
        joints = curve.joints or self.joints
        name = joints[0] if len(joints) == 1 else "joint"
        load = "force" if value == "N" else "torque"
        if curve.kind == "damping":
            return f"{name} rate ({abscissa})", 1.0, f"damping {load} ({value})"
        return f"{name} deflection ({abscissa})", 1.0, f"stiffness {load} ({value})"

    @property
    def response_label(self) -> str:
        """How figures label the response, with its unit where the response states one.

        ``"tip angular acceleration (rad/s$^2$)"`` for ``sensors: ["qacc:tip"]``; a MuJoCo
        sensor's unit is the model's to know, so ``"sensor tip_angacc"`` names it alone.
        """
        return self._response_label

    def units(self, index: int | None = None) -> tuple[str, str]:
        """The SI units of the unknown's abscissa and of its value, by joint type and unknown.

        ``("rad/s", "N m")`` for the damping of a hinge, ``("m/s", "N")`` for a slide joint's;
        ``("rad", "N m")`` and ``("m", "N")`` for a stiffness. The knots and the curve's
        values are in these units, whatever scale :meth:`axis_labels` draws them at.

        Args:
            index: which curve, for an unknown of several (required there).
        """
        curve = self._curve(index)
        joint = self._joint_id((curve.joints or self.joints)[0])
        slide = self.mj_model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE
        length, load = ("m", "N") if slide else ("rad", "N m")
        return (f"{length}/s" if curve.kind == "damping" else length), load

    # -- validation -----------------------------------------------------------------------------

    def check_release(self) -> float:
        """Refuse a structure that does not move, or barely moves, once released.

        One short simulation at the centre of the bounds, the prelude and the first tenth of
        the record (4096 samples at most): the unknown's abscissa at its joints (the rate for
        damping, the deflection for stiffness) must reach 1 % of the first knot, for each curve
        of an unknown of several (the rule and its reasons: :mod:`torchreal.sim._release`).

        Returns:
            The abscissa's peak over the probe, rad/s or m/s (rad or m for stiffness); for an
            unknown of several curves, the first curve's.

        Raises:
            ValueError: the structure does not move or barely moves, or the probe diverged; the
                message says which and how to start it moving.
        """
        space = self.parameter_space
        addresses = []
        for curve in self.curves:
            ids = [self._joint_id(j) for j in curve.joints or ()]
            addresses.append(
                (
                    np.asarray(self.mj_model.jnt_qposadr[ids], dtype=np.int64),
                    np.asarray(self.mj_model.jnt_dofadr[ids], dtype=np.int64),
                )
            )
        peaks, seconds = _release.release_peak(
            self.plan,
            _release.probe_pattern(space.lower, space.upper),
            qpos_adr=[qpos for qpos, _ in addresses],
            dof_adr=[dof for _, dof in addresses],
            substeps=self.substeps,
        )
        if not np.all(np.isfinite(peaks)):
            raise ValueError(
                "the probe simulation at the centre of the bounds diverged; check the model "
                "and the bounds"
            )
        for index, (curve, peak) in enumerate(zip(self.curves, peaks, strict=True)):
            unit = self.units(index)[0]
            first = float(np.asarray(curve.knots)[0])
            limit = _release.RELEASE_FRACTION * first
            if peak < limit:
                verb = "does not move" if peak == 0 else "barely moves"
                joints = ", ".join(repr(j) for j in curve.joints or ())
                abscissa = "rate" if curve.kind == "damping" else "deflection"
                raise ValueError(
                    f"the structure {verb} at the release: at the centre of the bounds, over "
                    f"the first {seconds:g} s of the record, the {abscissa} of {joints} peaks "
                    f"at {peak:.3g} {unit}, under {_release.RELEASE_FRACTION:.0%} of the "
                    f"first knot ({first:g} {unit}), so the unknown would never act; "
                    "release it away from equilibrium (initial: {qpos: ...} or {qvel: ...}, a "
                    "keyframe, a prelude) or place the knots where its joints move"
                )
        return float(peaks[0])

    def step_ratio(self, torques: ArrayLike) -> NDArray[np.float64]:
        r"""How hard each pattern drives the explicit integrator, (N,).

        For damping, the largest segment slope s times the joint's inverse inertia and the
        timestep, :math:`|s| M^{-1}_{jj} h`: the RK4 step of :math:`\dot v = -s M^{-1}_{jj} v`
        is unstable past 2.785 and inaccurate well before. For stiffness, the same for the
        frequency, :math:`h \sqrt{|s| M^{-1}_{jj}}`. For several curves, the largest of theirs.
        """
        parts = self.parameter_space.split(np.atleast_2d(np.asarray(torques, dtype=np.float64)))
        timestep = self.mj_model.opt.timestep
        ratios = []
        for curve, values, inverse in zip(
            self.curves, parts, self._curve_inverse_inertia, strict=True
        ):
            slopes = np.abs(segment_slopes(np.asarray(curve.knots), values)).max(axis=-1)
            if curve.kind == "stiffness":
                ratios.append(np.sqrt(slopes * inverse.max()) * timestep)
            else:
                ratios.append(slopes * inverse.max() * timestep)
        return np.asarray(np.max(ratios, axis=0), dtype=np.float64)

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
            kinds = "/".join(dict.fromkeys(c.kind for c in self.curves))
            raise ValueError(
                f"torques: pattern {i} is negative {kinds} {array[i]} (it would feed "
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

    def configure(self, model: mujoco.MjModel, torques: NDArray[np.float64]) -> None:
        """Write one pattern's values at the knots (K,) into ``model``'s elements."""
        self.plan.configure(model, torques)

    def _get_engine(self) -> RolloutEngine:
        """This structure's rollout engine for this process, built on first use."""
        if self._engine is None:
            self._engine = RolloutEngine(self.plan, nthread=self.nthread)
        return self._engine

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
                ``distributed.Client`` or its ``get_executor()`` (the structure's :attr:`plan`
                is sent once to every worker), or any ``concurrent.futures`` executor. Each task
                simulates a chunk of patterns on one MuJoCo thread; the workers need torchreal
                installed.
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
        responses = simulate_plan(
            self.plan,
            array,
            engine=self._get_engine,
            executor=executor,
            chunk_size=chunk_size,
            on_chunk=on_chunk,
            progress=progress,
            backend=backend,
            device=device,
        )
        return responses[0] if np.ndim(torques) == 1 else responses

    # -- model errors -------------------------------------------------------------------------

    @property
    def springs(self) -> tuple[str, ...]:
        """The joints with a spring of the model's own (MuJoCo ``stiffness`` > 0)."""
        return _perturb.sprung_joints(self.mj_model)

    def equilibrium(self) -> NDArray[np.float64]:
        """(nq,) the static equilibrium the release is measured from, computed once.

        The hinge and slide coordinates where the structure rests with the unknown at the
        centre of its bounds, the stable one nearest the release (:mod:`torchreal.sim._perturb`):
        the springs' references without gravity, the sag under it.

        Raises:
            ValueError: no stable equilibrium near the release or the reference configuration.
        """
        rest = getattr(self, "_rest", None)
        if rest is None:
            space = self.parameter_space
            rest = _perturb.equilibrium(self.plan, _release.probe_pattern(space.lower, space.upper))
            self._rest = rest
        return rest.copy()

    def perturbed(
        self,
        *,
        release: float = 1.0,
        stiffness: float = 1.0,
        joints: Sequence[str] | None = None,
    ) -> Structure:
        """This structure released ``release`` times as far, springs ``stiffness`` as stiff.

        The model errors refine can fit (``torchreal.inference.nuisance``). The release's
        departure from :meth:`equilibrium` and the prelude's excitation are scaled by
        ``release``; ``joints``' springs (MuJoCo's joint ``stiffness``; default every joint
        with one) by ``stiffness``. The twin shares no rollout buffers with this structure (as
        :meth:`detached`), and its :attr:`fingerprint` differs unless both factors are 1.

        Raises:
            ValueError: a factor that is not a positive finite number, a joint the model lacks
                or that has no spring, or a release amplitude for a structure that starts at its
                equilibrium and names no excitation in its prelude (nothing to scale).
        """
        if getattr(self, "_perturbation", None) is not None:
            raise ValueError("perturb the structure as built, not a perturbed twin")
        for name, factor in (("release", release), ("stiffness", stiffness)):
            try:
                _number(name, factor)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a positive factor, received {factor!r}") from None
        sprung = self.springs
        names = sprung if joints is None else tuple(joints)
        for name in names:
            if self._joint_id(name) < 0:
                raise ValueError(f"joints: the model has no joint named {name!r}")
            if name not in sprung:
                raise ValueError(f"joints: {name!r} has no spring (stiffness 0) to scale")
        excitation = getattr(self, "_excitation", ())
        rest = None
        if release != 1.0:
            rest = self.equilibrium()
            if _perturb.departure(self.plan, rest) == 0.0 and not excitation:
                raise ValueError(
                    "release: the structure starts at rest at its equilibrium and its motion "
                    "comes from its prelude, whose controls it does not name as an "
                    "excitation: there is no release amplitude to scale"
                )
        twin = self.detached()
        twin.plan = _perturb.perturbed_plan(
            self.plan,
            release=float(release),
            stiffness=float(stiffness),
            joints=[self._joint_id(name) for name in names],
            rest=rest,
            controls=excitation,
        )
        twin.mj_model = twin.plan.model
        if stiffness != 1.0:
            twin._rest = None  # other springs rest elsewhere under a load
        if release != 1.0 or (stiffness != 1.0 and names):
            twin._perturbation = (float(release), float(stiffness), names)
        return twin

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
