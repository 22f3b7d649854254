"""The Phase I Space Station Freedom of Gluck, Dai and Karplus, and its alpha-gimbal experiment."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from torchreal.sim import _build
from torchreal.sim._options import number as _number
from torchreal.sim.models import STATION_MJCF
from torchreal.sim.structure import Structure

__all__ = ["SpaceStation", "MJCF_PATH"]

MJCF_PATH = STATION_MJCF
"""The station's MJCF, kept as package data (:data:`torchreal.sim.models.STATION_MJCF`)."""

GIMBALS = ("alpha_starboard", "alpha_port")
ACCELEROMETERS = (
    "starboard_upper_angacc",
    "starboard_lower_angacc",
    "port_upper_angacc",
    "port_lower_angacc",
)
RATE_SENSORS = ("alpha_starboard_rate",)
"""The starboard gimbal's rate, the unknown's abscissa (the port gimbal's is the same)."""


class SpaceStation(Structure):
    """The paper's Space Station Freedom model with the alpha-gimbal damping torque as the unknown.

    Flexible central, starboard and port bodies and two solar-array wings per side, as chains of
    rigid links on hinge joints with stiffness (``torchreal/sim/assets/space_station.xml``). The
    experiment (the paper's section III.C): both alpha-gimbal servos slew the outboard bodies
    ``slew_angle`` relative to the central body along a cycloidal profile lasting
    ``slew_duration``, then are switched off; four angular accelerometers on the outer panels
    record the free decay about the gimbal axis (``frameangacc``, y component), averaged,
    every 0.01 s for 50 s.

    The unknown: the disturbance damping torque f(w) at each alpha gimbal, a function of the
    gimbal rate w, odd, f(0) = 0, piecewise linear through its values at ``knots``, flat past
    the last knot. The default knots are 4 rates evenly spaced on (0, 6e-4] rad/s: the free
    decay after this slew reaches gimbal rates of about 5.5e-4 rad/s at most.

    The admissible region (the paper's Fig. 7) is the wedge between two viscous lines,
    ``damping_bounds[0] * w <= f(w) <= damping_bounds[1] * w``, 2e3 to 2e4 N m s/rad by default:
    the lower line damps the dominant 1.47 Hz mode by about 0.12 % of critical (of the order of
    the structure's own 0.09 %), the upper by about 1.2 %, so that a response's decay over
    the 50 s ranges from a factor of about 4 to one of about 400 in amplitude. Bounds are
    functions of the rate, so a finer knot grid keeps them.

    Args:
        knots: (K,) gimbal rates in rad/s; default ``DEFAULT_KNOTS``.
        slew_angle: slew of the outboard bodies relative to the central body, rad.
        slew_duration: duration of the servo's slew, s; it sets the amplitude of the free
            decay (12 s gives a peak panel acceleration of about 0.005 rad/s^2).
        damping_bounds: (low, high) viscous coefficients in N m s/rad bounding the unknown.
        mjcf: the station's MJCF as text or a path; default the package's
            (:data:`MJCF_PATH`). A model directory rebuilds the station from the text it kept.
        sensors: the sensors whose mean is the response; default the four panel
            accelerometers. ``RATE_SENSORS`` records the two gimbal rates instead (rad/s),
            the abscissa of the unknown.
        **options: keywords of :class:`Structure` (``integrator``, ``substeps``, ``nthread``,
            ``structural_damping``, ``duration``, ...).

    Example:
        >>> station = SpaceStation(duration=1.0)
        >>> station.knots.tolist()
        [0.00015, 0.0003, 0.00045, 0.0006]
        >>> station.simulate(station.parameter_space.upper).shape
        (100,)
    """

    DEFAULT_KNOTS = np.linspace(0.0, 6.0e-4, 5)[1:]

    def __init__(
        self,
        knots: ArrayLike | None = None,
        *,
        slew_angle: float = float(np.deg2rad(15.0)),
        slew_duration: float = 12.0,
        damping_bounds: tuple[float, float] = (2.0e3, 2.0e4),
        mjcf: str | os.PathLike[str] | None = None,
        sensors: tuple[str, ...] = ACCELEROMETERS,
        **options: Any,
    ) -> None:
        if len(damping_bounds) != 2:
            raise ValueError(f"damping_bounds must be (low, high), received {damping_bounds!r}")
        low = _number("damping_bounds[0]", damping_bounds[0], positive=False)
        high = _number("damping_bounds[1]", damping_bounds[1], positive=False)
        if not 0 <= low <= high:
            raise ValueError(f"damping_bounds must satisfy 0 <= low <= high, got {damping_bounds}")
        # Checked here, before the slew's controls are computed from them.
        dt = _number("dt", options.get("dt", 0.01))
        self.slew_duration = _number("slew_duration", slew_duration)
        if self.slew_duration < dt:
            raise ValueError(
                f"slew_duration must be at least dt = {dt!r} s, received {slew_duration!r}"
            )
        self.slew_angle = _number("slew_angle", slew_angle, positive=False)
        if self.slew_angle == 0:
            raise ValueError("slew_angle must not be zero: without a slew there is no response")
        self.damping_bounds = (low, high)
        if mjcf is None:
            mjcf = MJCF_PATH.read_text()
        elif not (isinstance(mjcf, str) and mjcf.lstrip().startswith("<")):
            mjcf = Path(mjcf).read_text()
        spec = mujoco.MjSpec.from_string(mjcf)
        super().__init__(
            spec,
            joints=GIMBALS,
            sensors=sensors,
            knots=self.DEFAULT_KNOTS if knots is None else knots,
            lower=lambda w: low * np.abs(w),
            upper=lambda w: high * np.abs(w),
            unknown="damping",
            prelude=self._slew_controls(spec.compile(), dt),
            **options,
        )
        # A release amplitude scales the slew: its feed-forward controls, linear in the angle.
        self._excitation = tuple(
            _build.object_id(self.mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{g}_servo_ff")
            for g in GIMBALS
        )

    def axis_labels(self, index: int | None = None) -> tuple[str, float, str]:
        """Figures show the gimbal rate in mrad/s (see :meth:`Structure.axis_labels`)."""
        self._curve(index)  # the station's unknown is one curve: index None or 0
        return "gimbal rate (mrad/s)", 1e3, "damping torque (N m)"

    @property
    def response_label(self) -> str:
        """The four accelerometers' mean: the panels' angular acceleration about the gimbals."""
        return "panels' angular acceleration (rad/s$^2$)"

    def slew_reference(
        self, t: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        r"""The servo's cycloidal reference at times ``t`` (s): angle, rate and acceleration.

        .. math::
            q_{ref}(t) = \alpha \left(\frac{t}{T} - \frac{\sin(2\pi t/T)}{2\pi}\right),
            \qquad 0 \le t \le T.
        """
        tau = np.clip(np.asarray(t, dtype=np.float64) / self.slew_duration, 0.0, 1.0)
        angle = self.slew_angle * (tau - np.sin(2 * np.pi * tau) / (2 * np.pi))
        rate = self.slew_angle * (1 - np.cos(2 * np.pi * tau)) / self.slew_duration
        acceleration = self.slew_angle * 2 * np.pi * np.sin(2 * np.pi * tau) / self.slew_duration**2
        return angle, rate, acceleration

    def _slew_controls(self, model: mujoco.MjModel, dt: float) -> NDArray[np.float64]:
        """(n_prelude, nu) servo controls, one row per sample interval, for the slew.

        PD feedback about the reference plus feed-forward of the reference's rate and of its
        acceleration times the outboard side's rigid inertia about the gimbal axis. Without the
        inertia term the servo lags, and at shut-off the outboard bodies keep drifting at about
        1e-3 rad/s relative to the central body, so the free decay would probe the damping only
        around that drift rate.
        """
        t = dt * np.arange(int(round(self.slew_duration / dt)))
        angle, rate, acceleration = self.slew_reference(t)
        controls = np.zeros((t.size, model.nu))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        for gimbal in GIMBALS:
            feedforward = mujoco.mj_name2id(
                model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{gimbal}_servo_ff"
            )
            feedback = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{gimbal}_servo_fb")
            kp, kv = -model.actuator_gainprm[feedback, 1], -model.actuator_gainprm[feedback, 2]
            inertia = rigid_inertia_about(model, data, gimbal)
            controls[:, feedforward] = kp * angle + kv * rate + inertia * acceleration
            controls[:, feedback] = 1.0
        return controls


def rigid_inertia_about(model: mujoco.MjModel, data: mujoco.MjData, joint: str) -> float:
    """Moment of inertia (kg m^2) about a hinge's axis of everything it carries, held rigid."""
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    root, axis, anchor = model.jnt_bodyid[j], data.xaxis[j], data.xanchor[j]
    total = 0.0
    for body in range(model.nbody):
        ancestor = body
        while ancestor not in (0, root):
            ancestor = model.body_parentid[ancestor]
        if ancestor != root:
            continue
        rotation = data.ximat[body].reshape(3, 3)
        total += axis @ rotation @ np.diag(model.body_inertia[body]) @ rotation.T @ axis
        offset = data.xipos[body] - anchor
        perpendicular = offset - (offset @ axis) * axis
        total += model.body_mass[body] * perpendicular @ perpendicular
    return float(total)
