"""Realize many records: in this process, over local worker processes, or on a Dask cluster.

:func:`realize_records` reads each record here (a bad file is that record's error, and the rest
go on), sends the samples to where the classifier runs, and yields one JSON-ready dict per
record in the order given. A worker process loads the model once. On a Dask cluster the model
directory travels as its bytes, scattered once to every worker and checked there against its
manifest like any model directory, so the workers need torchreal but no shared file system.
"""

from __future__ import annotations

import glob
import hashlib
import os
import tempfile
from collections import deque
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from torchreal._io import atomic_write
from torchreal._progress import progress_bar
from torchreal.inference.realization import realize
from torchreal.inference.records import load_response
from torchreal.inference.refinement import refine
from torchreal.model import (
    MANIFEST,
    ModelDirectoryError,
    TrainedModel,
    load_model,
    verify_files,
)
from torchreal.sim import Structure
from torchreal.sim.dask import broadcast, close_client, connect_scheduler, executor_slots

__all__ = ["RECORD_SUFFIXES", "find_records", "realize_records"]

RECORD_SUFFIXES = (".csv", ".npy")


def find_records(arguments: Sequence[str]) -> list[str]:
    """The records named by ``arguments``, in the order given, each once.

    Files stand for themselves, directories for their .csv and .npy files (sorted) and glob
    patterns for their matches (sorted). An existing file is itself even when its name reads as
    a pattern (``trial[2].csv``). A name that is neither an existing file or directory nor a
    pattern stays as given, so that a missing file becomes that record's error.

    Raises:
        ValueError: a directory or a pattern holds no record.
    """
    found: list[str] = []
    seen: set[str] = set()
    for argument in arguments:
        if os.path.isfile(argument):
            matches = [argument]
        elif os.path.isdir(argument):
            matches = sorted(
                str(p) for p in Path(argument).iterdir() if p.suffix.lower() in RECORD_SUFFIXES
            )
            if not matches:
                raise ValueError(f"{argument}: a directory with no .csv or .npy record")
        elif glob.has_magic(argument):
            matches = sorted(p for p in glob.glob(argument, recursive=True) if os.path.isfile(p))
            if not matches:
                raise ValueError(f"{argument}: no record matches this pattern")
        else:
            matches = [argument]
        for match in matches:
            if match not in seen:
                seen.add(match)
                found.append(match)
    return found


@dataclass
class _ModelSource:
    """A model directory, by path (this machine) or by its files' bytes (a cluster's workers)."""

    path: str
    digest: str
    files: dict[str, bytes] | None = None

    @classmethod
    def of(cls, path: str, *, carry_files: bool) -> _ModelSource:
        manifest = verify_files(path)
        names = [MANIFEST, *manifest["files"]]
        digest = hashlib.sha256((Path(path) / MANIFEST).read_bytes()).hexdigest()
        files = {n: (Path(path) / n).read_bytes() for n in names} if carry_files else None
        return cls(path, digest, files)

    def _directory(self, rewrite: bool = False) -> str:
        if self.files is None:
            return self.path
        # One copy per model on each worker machine, written atomically and verified on load.
        directory = Path(tempfile.gettempdir()) / "torchreal-models" / self.digest[:32]
        if rewrite or not (directory / MANIFEST).is_file():
            directory.mkdir(parents=True, exist_ok=True)
            for name, data in self.files.items():
                if name != MANIFEST:
                    _write_bytes(directory / name, data)
            _write_bytes(directory / MANIFEST, self.files[MANIFEST])
        return str(directory)

    def load(self, with_structure: bool) -> tuple[TrainedModel, Structure | None]:
        """The model (and its structure, for refine), loaded once per process."""
        cached = _PROCESS_MODELS.get(self.digest)
        if cached is None or (with_structure and cached[1] is None):
            try:
                model = load_model(self._directory())
            except ModelDirectoryError:  # a copy damaged since it was written: write it again
                model = load_model(self._directory(rewrite=True))
            structure = model.build_structure(nthread=1) if with_structure else None
            cached = _PROCESS_MODELS[self.digest] = (model, structure)
        return cached


def _write_bytes(path: Path, data: bytes) -> None:
    atomic_write(path, lambda file: file.write(data))


# What each process has loaded, by the manifest's SHA-256.
_PROCESS_MODELS: dict[str, tuple[TrainedModel, Structure | None]] = {}


def _realize_one(
    source: _ModelSource,
    name: str,
    response: NDArray[np.float64],
    options: dict[str, Any],
    single_thread: bool,
) -> dict[str, Any]:
    """One record's result (runs where the task runs); a bad record's error is its result."""
    if single_thread:
        torch.set_num_threads(1)  # the workers are the parallelism
    try:
        model, structure = source.load(options["refine"])
        result: dict[str, Any] = {"response": name, "model": source.path}
        result |= realize(response, model).to_dict()
        if options["refine"] and structure is not None:
            # Its own rollout buffers: a worker may run several tasks in threads at once.
            own = structure.detached()
            try:
                refined = refine(
                    response,
                    model,
                    structure=own,
                    noise=options["noise"],
                    max_simulations=options["max_simulations"],
                )
            finally:
                own.close()
            result["refined"] = refined.to_dict(options["level"])
        return result
    except Exception as error:  # noqa: BLE001 - one record's failure, whatever it is, is its own
        return {"response": name, "error": _message(error)}


def _message(error: BaseException) -> str:
    """A record's error line: the message, with the kind where it is not a plain bad input."""
    if isinstance(error, OSError | ValueError | TypeError):
        return str(error)
    return f"{type(error).__name__}: {error}"


def _read(name: str, model: TrainedModel, source_dt: float | None) -> NDArray[np.float64]:
    return load_response(name, dt=model.dt, num_samples=model.num_samples, source_dt=source_dt)


def realize_records(
    records: Sequence[str],
    model_dir: str,
    *,
    refine: bool = False,
    noise: str = "white",
    level: float = 0.9,
    max_simulations: int | None = None,
    source_dt: float | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: bool = False,
) -> Iterator[dict[str, Any]]:
    """Realize each record with the model in ``model_dir``; one dict per record, in order.

    Args:
        records: record files (.csv or .npy, as :func:`~torchreal.inference.load_response` reads).
        model_dir: the model directory.
        refine: also fit each curve with the simulator in the loop (``refined``).
        noise: the records' noise model for refine, ``"white"`` or ``"proportional"``.
        level: the probability of refine's band.
        max_simulations: the most simulations refine may use per record (default: refine's,
            which follows the number of knots).
        source_dt: the sampling interval of one-column records.
        jobs: local worker processes (1: this process).
        scheduler: a Dask scheduler's address (or ``"local[:N]"``); default
            ``DASK_SCHEDULER_ADDRESS`` when set. It takes precedence over ``jobs``.
        progress: show a progress bar with rate and ETA.

    Yields:
        ``{"response": name, "model": model_dir, ...}`` with the fields of
        :meth:`~torchreal.inference.realization.Realization.to_dict` (and ``refined``), or
        ``{"response": name, "error": message}`` for a record that could not be realized.

    Raises:
        FileNotFoundError, ModelDirectoryError: the model directory (nothing is realized).
        ValueError: ``jobs`` below 1.
    """
    if int(jobs) != jobs or jobs < 1:
        raise ValueError(f"jobs must be a positive integer, received {jobs!r}")
    options = {
        "refine": refine,
        "noise": noise,
        "level": level,
        "max_simulations": max_simulations,
    }
    model = load_model(model_dir)  # a bad model directory stops everything, before any cluster
    client: Any = None
    bar = progress_bar(progress, total=len(records), desc="realize", unit="record")
    pool: ProcessPoolExecutor | None = None
    pending: deque[tuple[str, Future[dict[str, Any]]] | dict[str, Any]] = deque()
    try:
        client = connect_scheduler(scheduler)
        source = _ModelSource.of(model_dir, carry_files=client is not None)
        _PROCESS_MODELS.setdefault(source.digest, (model, None))  # loaded once here
        shared: Any = source
        submit: Any = None
        if client is not None:
            shared = broadcast(client, source)
            submit = client.submit
        elif jobs > 1:
            pool = ProcessPoolExecutor(jobs, mp_context=get_context("spawn"))
            submit = pool.submit
        # Records in flight: enough to keep every worker busy, few enough to bound memory.
        window = 1 if submit is None else 4 * executor_slots(client or pool)
        for name in records:
            try:
                response = _read(name, model, source_dt)
            except Exception as error:  # noqa: BLE001 - a MemoryError too: the rest go on
                pending.append({"response": name, "error": _message(error)})
            else:
                if submit is None:
                    pending.append(_realize_one(source, name, response, options, False))
                else:
                    future = submit(_realize_one, shared, name, response, options, True)
                    future.add_done_callback(lambda _: bar.update(1))
                    pending.append((name, future))
            while len(pending) > window or (pending and isinstance(pending[0], dict)):
                yield _result(pending.popleft(), bar)
        while pending:
            yield _result(pending.popleft(), bar)
    finally:
        bar.close()
        for item in pending:
            if not isinstance(item, dict):
                item[1].cancel()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        if client is not None:
            close_client(client)


def _result(item: tuple[str, Future[dict[str, Any]]] | dict[str, Any], bar: Any) -> dict[str, Any]:
    """A finished record's result; the bar counts the ones done here (futures count their own).

    A worker that died on a record (out of memory, killed) gives that record an error line.
    """
    if isinstance(item, dict):
        bar.update(1)
        return item
    name, future = item
    try:
        return future.result()
    except Exception as error:  # noqa: BLE001 - the record's own failure; the rest go on
        return {"response": name, "error": _message(error)}
