"""Dask clients: connecting to a scheduler or starting a LocalCluster, closing, recognising one.

Every use of ``distributed``'s client in torchreal goes through here: the simulations on an
executor (:mod:`torchreal.sim._remote`), the records realized on a cluster
(:mod:`torchreal.inference.many`), the training job's data module. ``distributed`` is optional
(``pip install "torchreal[distributed]"``), so it is imported when a function needs it, never when
this module is.

A scheduler address of ``"local"`` or ``"local:N"`` starts a ``LocalCluster`` on this machine; the
client owns it, and :func:`close_client` closes both.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import Any

__all__ = [
    "as_completed",
    "broadcast",
    "close_client",
    "connect_scheduler",
    "dask_client",
    "executor_slots",
]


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


def broadcast(client: Any, value: object) -> Any:
    """Send ``value`` once to every worker of ``client``; return the future tasks refer to it by.

    Tasks that take the future as an argument find ``value`` on their worker, so it travels once
    per worker, not once per task. Its key is fresh (``hash=False``), never another value's, so
    cancelling the future releases this value only.
    """
    (future,) = client.scatter([value], broadcast=True, hash=False)
    return future


def as_completed(futures: Iterable[Any]) -> Iterator[Any]:
    """Dask ``futures`` in the order they complete (a resubmitted one when it completes)."""
    from distributed import as_completed as completed

    yield from completed(futures)


def _local_cluster(address: str) -> Any:
    """A ``LocalCluster`` for ``"local"`` or ``"local:N"``: N single-threaded worker processes."""
    from distributed import LocalCluster

    count = address.partition(":")[2]
    if count and not (count.isdigit() and int(count) > 0):
        raise ValueError(f"scheduler: 'local:N' needs a positive N, received {address!r}")
    workers = int(count) if count else (os.cpu_count() or 1)
    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
    )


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
        from distributed import Client
    except ImportError:
        raise ImportError(
            f"a Dask scheduler ({address}) needs the distributed extra: "
            'pip install "torchreal[distributed]"'
        ) from None
    if address == "local" or address.startswith("local:"):
        return Client(_local_cluster(address))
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
