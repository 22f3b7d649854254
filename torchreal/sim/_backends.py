"""Where a batch of patterns is simulated: here, on an executor's workers, or on MuJoCo Warp.

:meth:`Structure.simulate <torchreal.sim.Structure.simulate>` validates the patterns and hands
its :class:`~torchreal.sim.plan.SimulationPlan` here, with the rollout engine it keeps for this
process. Every backend gives the responses of the same experiment; the CPU ones (in process or
on any executor) bit-identical to one another, MuJoCo Warp within its float32 error.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

import numpy as np
from numpy.typing import NDArray

from torchreal._progress import progress_bar
from torchreal.sim._engine import RolloutEngine
from torchreal.sim._remote import remote_chunk_size, run_chunks
from torchreal.sim._warp import simulate_warp
from torchreal.sim.dask import executor_slots
from torchreal.sim.plan import SimulationPlan

__all__ = ["BACKENDS", "simulate_plan"]

BACKENDS = ("mujoco", "warp")

OnChunk = Callable[[int, NDArray[np.float64]], None]


def simulate_plan(
    plan: SimulationPlan,
    torques: NDArray[np.float64],
    *,
    engine: Callable[[], RolloutEngine],
    executor: Executor | Any | None = None,
    chunk_size: int | None = None,
    on_chunk: OnChunk | None = None,
    progress: bool = False,
    backend: str = "mujoco",
    device: str | None = None,
) -> NDArray[np.float64]:
    """Simulate the validated patterns ``torques`` (N, K) of ``plan`` on the chosen backend.

    Args:
        plan: the experiment.
        torques: (N, K) patterns, already validated.
        engine: gives this process's rollout engine (called only to simulate here).
        executor: None for this process, a Dask client or its executor, or any
            ``concurrent.futures`` executor.
        chunk_size: patterns per task on an executor; default about two tasks per slot.
        on_chunk: ``on_chunk(offset, responses)`` for each chunk's (n, T) responses as it
            completes.
        progress: show a progress bar.
        backend: ``"mujoco"`` or ``"warp"``.
        device: the warp device for ``backend="warp"``.

    (:meth:`Structure.simulate <torchreal.sim.Structure.simulate>` tells each option in full.)

    Returns:
        float64 (N, num_samples) responses.

    Raises:
        ValueError: ``chunk_size`` is not a positive integer, an unknown ``backend``, or an
            executor with ``backend="warp"``.
        SimulationError: a simulation diverged; the message names the pattern.
    """
    if chunk_size is not None and (
        isinstance(chunk_size, bool) or int(chunk_size) != chunk_size or chunk_size < 1
    ):
        raise ValueError(f"chunk_size must be a positive integer, received {chunk_size!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be 'mujoco' or 'warp', received {backend!r}")
    if backend == "warp":
        if executor is not None:
            raise ValueError("backend='warp' runs one batch on one device: give no executor")
        responses = simulate_warp(plan, torques, device=device)
        if on_chunk is not None:
            on_chunk(0, responses)
        return responses
    out = np.empty((torques.shape[0], plan.num_samples))
    bar = progress_bar(progress, total=torques.shape[0], desc="simulate")

    def done(start: int, block: NDArray[np.float64]) -> None:
        out[start : start + block.shape[0]] = block
        bar.update(block.shape[0])
        if on_chunk is not None:
            on_chunk(start, block)

    try:
        if executor is None:
            local = engine()
            for start in range(0, torques.shape[0], local.chunk_size):
                done(start, local.simulate(torques[start : start + local.chunk_size], start))
        else:
            chunk = chunk_size or remote_chunk_size(torques.shape[0], executor_slots(executor))
            run_chunks(plan, torques, executor, int(chunk), done)
    finally:
        bar.close()
    return out
