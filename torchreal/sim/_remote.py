"""Simulating on an executor: a Dask cluster, or any ``concurrent.futures`` executor.

A batch is cut into chunks of patterns, one task each. Every task simulates its chunk on one
MuJoCo thread (the executor's workers are the parallelism), in rollout batches no larger than
a one-thread engine's, so a chunk's size costs no memory. Each simulation is its own rollout from
the same initial state, so the responses do not depend on the executor, the worker count or the
chunking: they are bit-identical to a local run.

What a task needs is the structure's :class:`~torchreal.sim.plan.SimulationPlan`. On a Dask
cluster the plan is scattered once to every worker (:func:`torchreal.sim.dask.broadcast`) and
each task refers to it, so only the patterns and the responses travel per chunk. The scheduler
resubmits the tasks of a worker that is lost; the caller gets each chunk as it completes (in
completion order, with its offset), so a cache can keep what is done.
"""

from __future__ import annotations

import concurrent.futures
import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from torchreal.sim._engine import RolloutEngine
from torchreal.sim.dask import as_completed, broadcast, dask_client
from torchreal.sim.plan import SimulationPlan

__all__ = ["remote_chunk_size", "run_chunks", "simulate_chunk"]

Chunk = Callable[[int, NDArray[np.float64]], None]

# The most patterns one task carries: about 2 MB of responses on the full station.
_MAX_CHUNK = 64


def remote_chunk_size(num_patterns: int, slots: int) -> int:
    """Patterns per task: about two tasks per slot (balance), at most 64 (memory, losses)."""
    return max(1, min(_MAX_CHUNK, math.ceil(num_patterns / (2 * max(slots, 1)))))


def simulate_chunk(
    plan: SimulationPlan, torques: NDArray[np.float64], offset: int
) -> NDArray[np.float64]:
    """Simulate ``torques`` (n, K) on one MuJoCo thread, in a one-thread engine's batches.

    Runs where the task runs (a worker), on an engine of its own, so tasks that share one
    scattered plan share no rollout buffers. ``offset`` is the chunk's place in the batch, so
    that a diverged simulation is named by its index there.
    """
    engine = RolloutEngine(plan, nthread=1)
    try:
        size = engine.chunk_size
        blocks = [
            engine.simulate(torques[start : start + size], offset + start)
            for start in range(0, torques.shape[0], size)
        ]
    finally:
        engine.close()
    return np.concatenate(blocks)


def _completed(futures: dict[Any, int]) -> Iterator[Any]:
    """``futures`` as they complete when they are ``concurrent.futures`` ones, else in order."""
    if all(isinstance(f, concurrent.futures.Future) for f in futures):
        yield from concurrent.futures.as_completed(futures)
    else:
        yield from futures


def run_chunks(
    plan: SimulationPlan,
    torques: NDArray[np.float64],
    executor: object,
    chunk: int,
    on_chunk: Chunk,
) -> None:
    """Simulate the validated ``torques`` (N, K) on ``executor``, ``chunk`` patterns a task.

    ``on_chunk(offset, responses)`` receives each chunk's (n, T) responses as it completes. A
    task's error (a diverged simulation) is raised here, and the tasks not yet done are
    cancelled.
    """
    starts = range(0, torques.shape[0], chunk)
    client = dask_client(executor)
    if client is not None:
        shared = broadcast(client, plan)
        futures = {
            client.submit(
                simulate_chunk, shared, torques[start : start + chunk], start, pure=False
            ): start
            for start in starts
        }
        try:
            for future in as_completed(futures):
                on_chunk(futures[future], future.result())
        finally:
            client.cancel([*futures, shared])
        return
    submitted = {
        executor.submit(simulate_chunk, plan, torques[start : start + chunk], start): start  # type: ignore[attr-defined]
        for start in starts
    }
    try:
        for future in _completed(submitted):
            on_chunk(submitted[future], future.result())
    finally:
        for future in submitted:
            future.cancel()
