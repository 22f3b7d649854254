"""Simulating on an executor: a Dask cluster, or any ``concurrent.futures`` executor.

A batch is cut into chunks of patterns, one task each. Every task simulates its chunk on one
MuJoCo thread (the executor's workers are the parallelism), in rollout batches no larger than
the structure's own, so a chunk's size costs no memory. Each simulation is its own rollout from
the same initial state, so the responses do not depend on the executor, the worker count or the
chunking: they are bit-identical to a local run.

On a Dask cluster the structure is scattered once to every worker (``broadcast=True``) and each
task refers to it, so only the patterns and the responses travel per chunk. The scheduler
resubmits the tasks of a worker that is lost; the caller gets each chunk as it completes (in
completion order, with its offset), so a cache can keep what is done.
"""

from __future__ import annotations

import concurrent.futures
import math
import os
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from torchreal.sim.structure import Structure

__all__ = [
    "close_client",
    "connect_scheduler",
    "dask_client",
    "executor_slots",
    "remote_chunk_size",
    "run_chunks",
]

Chunk = Callable[[int, NDArray[np.float64]], None]

# The most patterns one task carries: about 2 MB of responses on the full station.
_MAX_CHUNK = 64


def dask_client(executor: object) -> Any | None:
    """The ``distributed.Client`` behind ``executor`` (a client or its ``get_executor()``).

    None for any other executor, and when ``distributed`` is not installed.
    """
    try:
        from distributed import Client
        from distributed.cfexecutor import ClientExecutor
    except ImportError:
        return None
    if isinstance(executor, Client):
        return executor
    if isinstance(executor, ClientExecutor):
        return executor._client
    return None


def executor_slots(executor: object) -> int:
    """How many tasks ``executor`` runs at once: its workers' threads, or its pool size."""
    client = dask_client(executor)
    if client is not None:
        return max(int(sum(client.nthreads().values())), 1)
    return max(int(getattr(executor, "_max_workers", 0) or 1), 1)


def remote_chunk_size(num_patterns: int, slots: int) -> int:
    """Patterns per task: about two tasks per slot (balance), at most 64 (memory, losses)."""
    return max(1, min(_MAX_CHUNK, math.ceil(num_patterns / (2 * max(slots, 1)))))


def simulate_chunk(
    structure: Structure, torques: NDArray[np.float64], offset: int
) -> NDArray[np.float64]:
    """Simulate ``torques`` (n, K) on one MuJoCo thread, in the structure's rollout batches.

    Runs where the task runs (a worker): the structure is copied, not touched, so tasks that
    share one scattered structure do not share its rollout buffers.
    """
    detached = structure.detached(nthread=1)
    try:
        size = detached._get_engine().chunk_size
        blocks = [
            detached._simulate_chunk(torques[start : start + size], offset + start)
            for start in range(0, torques.shape[0], size)
        ]
    finally:
        detached.close()
    return np.concatenate(blocks)


def _completed(futures: dict[Any, int]) -> Iterator[Any]:
    """``futures`` as they complete when they are ``concurrent.futures`` ones, else in order."""
    if all(isinstance(f, concurrent.futures.Future) for f in futures):
        yield from concurrent.futures.as_completed(futures)
    else:
        yield from futures


def run_chunks(
    structure: Structure,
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
        from distributed import as_completed

        # Once per worker, not per chunk; hash=False: a fresh key, never another structure's.
        (shared,) = client.scatter([structure], broadcast=True, hash=False)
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
        executor.submit(simulate_chunk, structure, torques[start : start + chunk], start): start  # type: ignore[attr-defined]
        for start in starts
    }
    try:
        for future in _completed(submitted):
            on_chunk(submitted[future], future.result())
    finally:
        for future in submitted:
            future.cancel()


def connect_scheduler(address: str | None, *, timeout: float = 10.0) -> Any | None:
    """A ``distributed.Client`` for ``address``, or None to simulate in this process.

    Args:
        address: a scheduler's address (``tcp://host:8786``); ``"local"`` or ``"local:N"`` for
            a ``LocalCluster`` of N single-threaded worker processes on this machine (default
            one per CPU), on the loopback interface; None for ``DASK_SCHEDULER_ADDRESS`` when
            it is set, else no cluster.
        timeout: seconds to wait for a remote scheduler.

    Raises:
        ImportError: ``distributed`` is not installed (``pip install "torchreal[distributed]"``).
        ValueError: ``"local:N"`` with N not a positive integer.
        OSError: the scheduler cannot be reached.
    """
    address = address or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if address is None:
        return None
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ImportError(
            f"a Dask scheduler ({address}) needs the distributed extra: "
            'pip install "torchreal[distributed]"'
        ) from None
    if address == "local" or address.startswith("local:"):
        count = address.partition(":")[2]
        if count and not (count.isdigit() and int(count) > 0):
            raise ValueError(f"scheduler: 'local:N' needs a positive N, received {address!r}")
        workers = int(count) if count else (os.cpu_count() or 1)
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
        )
        return Client(cluster)
    try:
        return Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError) as error:
        raise OSError(f"cannot reach the Dask scheduler at {address}: {error}") from None


def close_client(client: Any) -> None:
    """Close ``client``, and the LocalCluster :func:`connect_scheduler` started with it."""
    cluster = client.cluster  # None for a client of a remote scheduler
    client.close()
    if cluster is not None:
        cluster.close()
