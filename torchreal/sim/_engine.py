"""Batched rollouts of one compiled structure over many sets of actuator parameters.

Each simulation gets its own copy of the model (MuJoCo's rollout takes one model per trajectory),
and the copies are reused from chunk to chunk, so a batch costs one model copy per slot, not per
simulation. All stepping happens inside MuJoCo's threads.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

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
    """Runs open-loop rollouts of ``model`` in chunks of ``chunk_size`` on ``nthread`` threads.

    Args:
        model: the compiled model; it is copied, never modified.
        initial_state: (nstate,) full physics state (``mjSTATE_FULLPHYSICS``) to start from.
        control: (nstep, nu) open-loop controls, row k applied during step k.
        rows: (nrow,) indices of the steps whose sensor data is kept.
        nthread: MuJoCo threads; 1 steps on the calling thread.
        chunk_size: simulations per rollout call.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        initial_state: NDArray[np.float64],
        control: NDArray[np.float64],
        rows: NDArray[np.int64],
        *,
        nthread: int,
        chunk_size: int,
    ) -> None:
        self.model = model
        self.nstep = int(control.shape[0])
        self.rows = rows
        self.nthread = nthread
        self.chunk_size = chunk_size
        self._initial_state = np.ascontiguousarray(np.tile(initial_state, (chunk_size, 1)))
        self._control = np.ascontiguousarray(np.tile(control, (chunk_size, 1, 1)))
        nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        self._state = np.empty((chunk_size, self.nstep, nstate))
        self._sensordata = np.empty((chunk_size, self.nstep, model.nsensordata))
        self._models = [copy.copy(model) for _ in range(chunk_size)]
        self._datas = [mujoco.MjData(model) for _ in range(max(nthread, 1))]
        self._pool: _Pool | None = _Pool(nthread)
        self._t0 = float(initial_state[0])

    def run(self, n: int, configure: Configure) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Roll out ``n <= chunk_size`` simulations.

        Args:
            n: number of simulations in this chunk.
            configure: ``configure(model, i)`` writes simulation i's parameters into ``model``.

        Returns:
            ``(sensordata, time)``: (n, nrow, nsensordata) sensor data at ``rows`` and (n, nstep)
            the simulation time after each step, for the caller's divergence checks.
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
            nstep=self.nstep,
            state=state,
            sensordata=sensordata,
            chunk_size=1,
        )
        return sensordata[:, self.rows, :], state[:, :, 0].copy()

    def expected_time(self) -> NDArray[np.float64]:
        """(nstep,) simulation time after each step of a healthy rollout."""
        return self._t0 + self.model.opt.timestep * np.arange(1, self.nstep + 1)

    def close(self) -> None:
        """Shut the thread pool down."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None
