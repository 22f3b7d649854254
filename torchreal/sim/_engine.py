"""MuJoCo's batched rollouts of a simulation plan, in this process, for many patterns at once.

Each simulation gets its own copy of the plan's model (MuJoCo's rollout takes one model per
trajectory), and the copies are reused from chunk to chunk, so a batch costs one model copy per
slot, not per simulation. All stepping happens inside MuJoCo's threads.

Joint accelerations: MuJoCo's rollout records the state and the sensor data, and MuJoCo has no
sensor of ``qacc``. Where the plan's response needs it, ``qacc`` is computed after the rollout
by ``mj_forward`` at each recorded step's starting state (the state the rollout recorded after
the step before), with that step's controls: the forward pass the step itself began with. The
rollout's state leaves out the constraint solver's warm start, so with constraints active
(joint limits, contacts) this ``qacc`` is the simulated one to the solver's tolerance; without,
it is the same. It costs one forward pass per sample, on the calling thread, and Python's overhead
with it: on Gymnasium's double pendulum (nv = 3, one thread) a ``qacc`` response takes twice as
long to simulate as a ``qvel`` one.

Divergence: MuJoCo resets a simulation whose ``qpos``, ``qvel`` or ``qacc`` is NaN or exceeds
``mjMAXVAL`` in magnitude, and goes on; its clock then jumps back, which is how a reset is told
here, besides a response that is not finite.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from torchreal.sim.errors import SimulationError
from torchreal.sim.plan import SimulationPlan

__all__ = ["RolloutEngine"]

Configure = Callable[[mujoco.MjModel, int], None]


class _Pool:
    """A persistent MuJoCo rollout thread pool, or the one-shot function where that is missing."""

    def __init__(self, nthread: int) -> None:
        # nthread=0 tells MuJoCo to roll out on the calling thread, without a pool.
        self._nthread = nthread if nthread > 1 else 0
        self._rollout = (
            rollout.Rollout(nthread=self._nthread) if hasattr(rollout, "Rollout") else None
        )

    def rollout(self, *args: object, **kwargs: object) -> None:
        if self._rollout is not None:
            self._rollout.rollout(*args, **kwargs)
        else:  # mujoco releases without the Rollout class
            rollout.rollout(*args, **kwargs)

    def close(self) -> None:
        if self._rollout is not None:
            self._rollout.close()


class RolloutEngine:
    """Simulates ``plan`` for up to ``chunk_size`` patterns per call on ``nthread`` threads.

    Args:
        plan: the experiment; its model is copied, never modified.
        nthread: MuJoCo threads; 1 steps on the calling thread.
        chunk_size: simulations per rollout call; default ``max(4 * nthread, 8)``, enough to
            keep every thread busy.
    """

    def __init__(
        self, plan: SimulationPlan, *, nthread: int, chunk_size: int | None = None
    ) -> None:
        self.plan = plan
        self.nthread = nthread
        self.chunk_size = max(4 * nthread, 8) if chunk_size is None else chunk_size
        model, size = plan.model, self.chunk_size
        self._initial_state = np.ascontiguousarray(np.tile(plan.initial_state, (size, 1)))
        self._control = np.ascontiguousarray(np.tile(plan.control, (size, 1, 1)))
        nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        self._state = np.empty((size, plan.nstep, nstate))
        self._sensordata = np.empty((size, plan.nstep, model.nsensordata))
        self._models = [copy.copy(model) for _ in range(size)]
        self._datas = [mujoco.MjData(model) for _ in range(max(nthread, 1))]
        self._pool: _Pool | None = _Pool(nthread)
        self._t0 = float(plan.initial_state[0])
        self._forward_data = mujoco.MjData(model) if plan.records_qacc else None

    def simulate(self, torques: NDArray[np.float64], offset: int = 0) -> NDArray[np.float64]:
        """Responses (n, num_samples) of ``n <= chunk_size`` patterns (n, K), already validated.

        Raises:
            SimulationError: a simulation diverged; the message names its pattern as
                ``offset + i``, its index in the caller's batch.
        """
        sensordata, time = self._rollout(
            torques.shape[0], lambda model, i: self.plan.configure(model, torques[i])
        )
        # A diverged MuJoCo simulation is reset and goes on: its clock jumps back.
        diverged = ~np.all(np.abs(time - self._expected_time()) < 0.5 * self.plan.timestep, 1)
        responses = sensordata @ self.plan.sensor_weights
        diverged |= ~np.all(np.isfinite(responses), axis=1)
        if self.plan.records_qacc and not diverged.any():
            responses = responses + self._weighted_qacc(torques.shape[0])
            diverged |= ~np.all(np.isfinite(responses), axis=1)
        if diverged.any():
            i = int(np.argmax(diverged))
            raise SimulationError(
                f"torques: the simulation of pattern {offset + i} {torques[i]} diverged"
            )
        return responses

    def _rollout(
        self, n: int, configure: Configure
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Roll out ``n`` simulations; ``configure(model, i)`` writes pattern i into its model.

        Returns:
            ``(sensordata, time)``: (n, num_samples, nsensordata) the sensor data at the plan's
            rows and (n, nstep) the simulation time after each step.
        """
        if self._pool is None:
            raise RuntimeError("this rollout engine was closed")
        models = self._models[:n]
        for i, model in enumerate(models):
            configure(model, i)
        state, sensordata = self._state[:n], self._sensordata[:n]
        self._pool.rollout(
            models,
            self._datas,
            self._initial_state[:n],
            self._control[:n],
            nstep=self.plan.nstep,
            state=state,
            sensordata=sensordata,
            chunk_size=1,
        )
        return sensordata[:, self.plan.rows, :], state[:, :, 0].copy()

    def _weighted_qacc(self, n: int) -> NDArray[np.float64]:
        """(n, num_samples) ``qacc @ qacc_weights`` at the recorded steps of the last rollout.

        Each sample's ``qacc`` comes from ``mj_forward`` at the state its step started from,
        with the pattern's model and the step's controls (see the module's note).
        """
        plan, data = self.plan, self._forward_data
        if data is None:
            raise RuntimeError("this engine's plan records no qacc")
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
        out = np.empty((n, plan.num_samples))
        for i, model in enumerate(self._models[:n]):
            for k, row in enumerate(plan.rows):
                start = plan.initial_state if row == 0 else self._state[i, row - 1]
                mujoco.mj_setState(model, data, start, spec)
                data.ctrl[:] = plan.control[row]
                mujoco.mj_forward(model, data)
                out[i, k] = data.qacc @ plan.qacc_weights
        return out

    def _expected_time(self) -> NDArray[np.float64]:
        """(nstep,) simulation time after each step of a healthy rollout."""
        return self._t0 + self.plan.timestep * np.arange(1, self.plan.nstep + 1, dtype=np.float64)

    def close(self) -> None:
        """Shut the thread pool down."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None
