r"""The experiment a structure simulates, as one frozen value that every backend reads.

A :class:`~torchreal.sim.Structure` builds its plan once, when it is built. The backends (MuJoCo's
rollouts in this process, the tasks on an executor's workers, MuJoCo Warp) read the plan and
nothing else of the structure, and the plan is all that travels to a worker.

The simulation of one pattern :math:`\theta` (K values of the unknown at the knots):

1. write :math:`\theta` into a copy of ``model``'s clamp elements
   (:meth:`SimulationPlan.configure`);
2. start from ``initial_state`` and step ``nstep`` times, row k of ``control`` applied during
   step k;
3. sample k of the response is ``sensordata @ sensor_weights + qacc @ qacc_weights`` as step
   ``rows[k]`` computes them, at the state that step starts from (MuJoCo has no sensor of the
   joint accelerations; ``qacc_weights`` is zero unless the response names ``qacc:JOINT``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from torchreal.sim.elements import UnknownKind, set_clamped_elements

__all__ = ["PlanCurve", "SimulationPlan"]


def _frozen(array: NDArray[Any], dtype: type) -> NDArray[Any]:
    """A read-only copy of ``array``: the plan's arrays cannot change under a backend."""
    copy: NDArray[Any] = np.array(array, dtype=dtype)
    copy.setflags(write=False)
    return copy


@dataclass(frozen=True, eq=False)
class PlanCurve:
    """One curve of the unknown as the plan writes it: its clamp elements at its joints.

    Attributes:
        kind: ``"damping"`` or ``"stiffness"``.
        knots: (K_c,) the curve's knot abscissae, rad/s or m/s (damping), rad or m (stiffness).
        element_ids: (J_c, K_c) actuator ids of its clamp elements, one row per joint.
        references: (J_c,) each joint's spring reference position, where its deflection is 0.
        start: where its K_c values begin in a pattern.
    """

    kind: UnknownKind
    knots: NDArray[np.float64]
    element_ids: NDArray[np.int64]
    references: NDArray[np.float64]
    start: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "knots", _frozen(self.knots, np.float64))
        object.__setattr__(self, "element_ids", _frozen(self.element_ids, np.int64))
        object.__setattr__(self, "references", _frozen(self.references, np.float64))

    @property
    def stop(self) -> int:
        """Where its values end in a pattern."""
        return self.start + int(self.knots.shape[0])


@dataclass(frozen=True, eq=False)
class SimulationPlan:
    """What a backend needs to simulate a structure's experiment for any pattern of the unknown.

    Build one with :meth:`build`. Equality is identity (the arrays have no single truth value).

    Attributes:
        model: the compiled model with the unknown's clamp actuators (their parameters are
            placeholders until :meth:`configure`); backends copy it and never modify it.
        initial_state: (nstate,) full physics state (``mjSTATE_FULLPHYSICS``) at the start.
        control: (nstep, nu) open-loop controls, row k applied during step k: the prelude's rows
            held over each sample's substeps, zero for the clamp actuators and afterwards.
        rows: (num_samples,) indices of the steps whose sensor data make the samples.
        sensor_weights: (nsensordata,) weights whose dot product with the sensor data is a
            sample of the response.
        curves: the unknown's curves (one, or several end to end in a pattern of K values).
        qacc_weights: (nv,) weights whose dot product with ``qacc`` is added to a sample; all
            zero when the response names no joint acceleration.
    """

    model: mujoco.MjModel
    initial_state: NDArray[np.float64]
    control: NDArray[np.float64]
    rows: NDArray[np.int64]
    sensor_weights: NDArray[np.float64]
    curves: tuple[PlanCurve, ...]
    qacc_weights: NDArray[np.float64]

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                dtype = np.int64 if field.name == "rows" else np.float64
                object.__setattr__(self, field.name, _frozen(value, dtype))

    @classmethod
    def build(
        cls,
        model: mujoco.MjModel,
        *,
        initial_state: NDArray[np.float64],
        prelude: NDArray[np.float64],
        substeps: int,
        num_samples: int,
        sensor_weights: NDArray[np.float64],
        curves: tuple[PlanCurve, ...],
        qacc_weights: NDArray[np.float64] | None = None,
    ) -> SimulationPlan:
        """The plan of an experiment: ``prelude``, then ``num_samples`` recorded samples.

        Args:
            model: the compiled model (see the class's attributes for this and the rest).
            initial_state: (nstate,) full physics state at the start.
            prelude: (n_prelude, nu_own) controls of the model's own actuators (its first
                ``nu_own``), one row per sample interval, each held for ``substeps`` steps.
            substeps: integration steps per sample.
            num_samples: samples recorded after the prelude, one every ``substeps`` steps.
            sensor_weights: (nsensordata,) the response's weights on the sensor data.
            curves: the unknown's curves, their values end to end in a pattern.
            qacc_weights: (nv,) the response's weights on ``qacc``; default none.
        """
        prelude_samples = prelude.shape[0]
        nstep = (prelude_samples + num_samples) * substeps
        control = np.zeros((nstep, model.nu))
        held = np.repeat(prelude, substeps, axis=0)
        control[: held.shape[0], : prelude.shape[1]] = held
        return cls(
            model=model,
            initial_state=initial_state,
            control=control,
            rows=(prelude_samples + np.arange(num_samples)) * substeps,
            sensor_weights=sensor_weights,
            curves=tuple(curves),
            qacc_weights=np.zeros(model.nv) if qacc_weights is None else qacc_weights,
        )

    @property
    def nstep(self) -> int:
        """Integration steps of one simulation, prelude included."""
        return int(self.control.shape[0])

    @property
    def num_samples(self) -> int:
        """T, samples of one response."""
        return int(self.rows.shape[0])

    @property
    def records_qacc(self) -> bool:
        """Whether the response needs ``qacc``, which no sensor records."""
        return bool(np.any(self.qacc_weights))

    @property
    def timestep(self) -> float:
        """The integration timestep, s."""
        return float(self.model.opt.timestep)

    @property
    def num_knots(self) -> int:
        """K, the values of one pattern (every curve's knots)."""
        return self.curves[-1].stop

    def configure(self, model: mujoco.MjModel, torques: NDArray[np.float64]) -> None:
        """Write one pattern's values at the knots (K,) into ``model``'s clamp elements."""
        for curve in self.curves:
            values = torques[curve.start : curve.stop]
            for ids, reference in zip(curve.element_ids, curve.references, strict=True):
                set_clamped_elements(model, ids, curve.knots, values, curve.kind, reference)
