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

__all__ = ["SimulationPlan"]


def _frozen(array: NDArray[Any], dtype: type) -> NDArray[Any]:
    """A read-only copy of ``array``: the plan's arrays cannot change under a backend."""
    copy: NDArray[Any] = np.array(array, dtype=dtype)
    copy.setflags(write=False)
    return copy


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
        knots: (K,) knot abscissae of the unknown, rad/s or m/s (damping), rad or m (stiffness).
        unknown: ``"damping"`` or ``"stiffness"``.
        element_ids: (J, K) actuator ids of the clamp elements, one row per joint.
        references: (J,) each joint's spring reference position, where its deflection is zero.
        qacc_weights: (nv,) weights whose dot product with ``qacc`` is added to a sample; all
            zero when the response names no joint acceleration.
    """

    model: mujoco.MjModel
    initial_state: NDArray[np.float64]
    control: NDArray[np.float64]
    rows: NDArray[np.int64]
    sensor_weights: NDArray[np.float64]
    knots: NDArray[np.float64]
    unknown: UnknownKind
    element_ids: NDArray[np.int64]
    references: NDArray[np.float64]
    qacc_weights: NDArray[np.float64]

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                dtype = np.int64 if field.name in ("rows", "element_ids") else np.float64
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
        knots: NDArray[np.float64],
        unknown: UnknownKind,
        element_ids: NDArray[np.int64],
        references: NDArray[np.float64],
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
            knots: (K,) the unknown's knots.
            unknown: ``"damping"`` or ``"stiffness"``.
            element_ids: (J, K) the clamp actuators' ids.
            references: (J,) the joints' spring references.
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
            knots=knots,
            unknown=unknown,
            element_ids=element_ids,
            references=references,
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

    def configure(self, model: mujoco.MjModel, torques: NDArray[np.float64]) -> None:
        """Write one pattern's values at the knots (K,) into ``model``'s clamp elements."""
        for ids, reference in zip(self.element_ids, self.references, strict=True):
            set_clamped_elements(model, ids, self.knots, torques, self.unknown, reference)
