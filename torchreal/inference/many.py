"""Realize many records: in this process, over local worker processes, or on a Dask cluster.

:func:`realize_records` reads each record here (a bad file is that record's error, and the rest
go on), sends the samples to where the classifier runs, and yields one JSON-ready dict per
record in the order given. A worker process loads the model once. On a Dask cluster the model
directory travels as its bytes, scattered once to every worker, so the workers need torchreal
but no shared file system. A worker uses exactly the bytes it was sent: it checks them against
the SHA-256 the client computed over all of them, writes them to a directory of its own made
for this load (``tempfile.mkdtemp``: mode 0700, a fresh name), loads the model from there pinned
to the client's manifest digest, and removes the directory. Nothing found on the worker's disk,
at any path, is ever used in their place. Local worker processes load the directory itself,
pinned to the digest of the model loaded here.
"""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import os
import shutil
import tempfile
from collections import deque
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import torch

from torchreal._progress import progress_bar
from torchreal.inference.amplitude import refined_fields
from torchreal.inference.measured import Detrend, MeasuredRecord, Release, load_record
from torchreal.inference.realization import realize, require_emulator, sensor_count
from torchreal.inference.refinement import refine
from torchreal.model import MANIFEST, ModelDirectoryError, TrainedModel, load_model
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
    """A model, by its directory (this machine) or by its files' bytes (a cluster's workers).

    Attributes:
        path: the model directory on the client's machine.
        digest: the model's :attr:`~torchreal.model.TrainedModel.digest` (its manifest's
            SHA-256); whatever loads it pins it to this.
        files: the directory's files by name, for workers elsewhere; None to load ``path``.
        files_digest: the client's SHA-256 over every byte of ``files`` (:func:`_files_digest`).
    """

    path: str
    digest: str
    files: dict[str, bytes] | None = None
    files_digest: str | None = None

    @classmethod
    def of(cls, model: TrainedModel, *, carry_files: bool) -> _ModelSource:
        """The source of ``model`` (as loaded here); with its files' bytes when ``carry_files``.

        The bytes read must be those of the model loaded: the manifest's digest and every
        file's SHA-256 are checked again on them, so a directory replaced in between is refused.
        """
        if not carry_files:
            return cls(str(model.directory), model.digest)
        names = [MANIFEST, *model.manifest["files"]]
        files = {name: (model.directory / name).read_bytes() for name in names}
        changed = hashlib.sha256(files[MANIFEST]).hexdigest() != model.digest or any(
            hashlib.sha256(files[name]).hexdigest() != entry["sha256"]
            for name, entry in model.manifest["files"].items()
        )
        if changed:
            raise ModelDirectoryError(
                f"{model.directory}: the model directory changed while it was being read"
            )
        return cls(str(model.directory), model.digest, files, _files_digest(files))

    @property
    def key(self) -> str:
        """What identifies the loaded model in a process: the digest of what was sent or pinned."""
        return self.files_digest or self.digest

    def load(
        self, with_structure: bool, expected: str | None = None
    ) -> tuple[TrainedModel, Structure | None]:
        """The model (and its structure, for refine), loaded once per process.

        Args:
            with_structure: rebuild the structure too.
            expected: the :attr:`key` the client computed, sent with each task rather than with
                the files: the files and their digest travel together (scattered to the
                workers, perhaps copied between them), so a copy altered on the way with its
                digest recomputed is caught only by a digest that came another way.
        """
        if expected is not None and self.key != expected:
            raise ModelDirectoryError(
                f"{self.path}: the model on this worker is not the one the client sent (its "
                f"digest {self.key[:16]}... is not the task's {expected[:16]}...); not used"
            )
        cached = _PROCESS_MODELS.get(self.key)
        if cached is None or (with_structure and cached[1] is None):
            if self.files is None:
                model = load_model(self.path, expect_digest=self.digest)
            else:
                model = self._load_sent(self.files)
            structure = model.build_structure(nthread=1) if with_structure else None
            cached = _PROCESS_MODELS[self.key] = (model, structure)
        return cached

    def _load_sent(self, files: dict[str, bytes]) -> TrainedModel:
        """Load the model from the bytes sent, in a private directory made for it and removed."""
        if _files_digest(files) != self.files_digest:
            raise ModelDirectoryError(
                f"{self.path}: the model's files on this worker do not match the SHA-256 the "
                "client sent (damaged in transit or altered); the model is not used"
            )
        directory = Path(tempfile.mkdtemp(prefix="torchreal-model-"))
        try:
            for name, data in files.items():
                if Path(name).name != name or name in (".", ".."):
                    raise ModelDirectoryError(f"{self.path}: a file name {name!r} not in it")
                with (directory / name).open("xb") as file:
                    file.write(data)
            model = load_model(directory, expect_digest=self.digest)
        finally:
            shutil.rmtree(directory, ignore_errors=True)
        # The programs and files are in memory now; name the directory the client loaded.
        return dataclasses.replace(model, directory=Path(self.path))


def _files_digest(files: dict[str, bytes]) -> str:
    """SHA-256 over every file's name and bytes, in name order, each length-prefixed."""
    digest = hashlib.sha256()
    for name in sorted(files):
        for part in (name.encode(), files[name]):
            digest.update(len(part).to_bytes(8, "little"))
            digest.update(part)
    return digest.hexdigest()


# What each process has loaded, by the digest of what it was sent or pinned to.
_PROCESS_MODELS: dict[str, tuple[TrainedModel, Structure | None]] = {}


def _realize_one(
    source: _ModelSource,
    name: str,
    response: MeasuredRecord,
    options: dict[str, Any],
    single_thread: bool,
    expected: str | None = None,
) -> dict[str, Any]:
    """One record's result (runs where the task runs); a bad record's error is its result.

    ``expected`` is the client's :attr:`_ModelSource.key`, which the task carries apart from
    the model's files (see :meth:`_ModelSource.load`).
    """
    if single_thread:
        torch.set_num_threads(1)  # the workers are the parallelism
    try:
        model, structure = source.load(options["refine"], expected)
        result: dict[str, Any] = {
            "response": name,
            "model": source.path,
            "model_digest": source.digest,
        }
        result |= realize(response, model, emulated=options["emulated"]).to_dict()
        if options["refine"] and structure is not None:
            # Its own rollout buffers: a worker may run several tasks in threads at once.
            own = structure.detached()
            try:
                refined = refine(
                    response,
                    model,
                    structure=own,
                    noise=options["noise"],
                    nuisance=options.get("nuisance", False),
                    objective=options.get("objective", "time"),
                    max_simulations=options["max_simulations"],
                )
                result["refined"], _ = refined_fields(refined, own, options["level"])
            finally:
                own.close()
        return result
    except Exception as error:  # noqa: BLE001 - one record's failure, whatever it is, is its own
        return {"response": name, "error": _message(error)}


def _message(error: BaseException) -> str:
    """A record's error line: the message, with the kind where it is not a plain bad input."""
    if isinstance(error, OSError | ValueError | TypeError):
        return str(error)
    return f"{type(error).__name__}: {error}"


def _read(name: str, model: TrainedModel, options: dict[str, Any]) -> MeasuredRecord:
    return load_record(
        name, dt=model.dt, num_samples=model.num_samples, sensors=sensor_count(model), **options
    )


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
    expect_digest: str | None = None,
    start: float | None = None,
    stop: float | None = None,
    release: Release = "auto",
    detrend: Detrend = "none",
    nuisance: bool | Sequence[str] = False,
    objective: str = "time",
    emulated: bool = False,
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
        expect_digest: the model's manifest digest when it is pinned
            (:func:`~torchreal.model.load_model`'s ``expect_digest``).
        start: each record's release, s (see :func:`~torchreal.inference.realize`, as are
            the next three).
        stop: drop each record's samples after this time, s.
        release: without ``start``, ``"auto"`` or ``"first"``.
        detrend: ``"none"``, ``"offset"`` or ``"linear"``.
        nuisance: refine fits each record's gain, offset, time shift and frequency scale
            too, or the nuisances named (:func:`~torchreal.inference.refine`'s ``nuisance``).
        objective: what refine fits, ``"time"`` or ``"envelope"`` (refine's ``objective``).
        emulated: also decide each record by the emulator of the model's training responses
            (``emulated``; :func:`~torchreal.inference.realize`'s ``emulated``), built once
            per process.

    Yields:
        ``{"response": name, "model": model_dir, "model_digest": digest, ...}`` with the fields of
        :meth:`~torchreal.inference.realization.Realization.to_dict` (and ``refined``), or
        ``{"response": name, "error": message}`` for a record that could not be realized.

    Raises:
        FileNotFoundError, ModelDirectoryError: the model directory (nothing is realized).
        ValueError: ``jobs`` below 1, or ``emulated`` with a model directory that holds no
            ``emulator.npz`` (nothing is realized).
    """
    if int(jobs) != jobs or jobs < 1:
        raise ValueError(f"jobs must be a positive integer, received {jobs!r}")
    options = {
        "refine": refine,
        "noise": noise,
        "level": level,
        "max_simulations": max_simulations,
        "nuisance": nuisance if isinstance(nuisance, bool) else list(nuisance),
        "objective": objective,
        "emulated": bool(emulated),
    }
    reading: dict[str, Any] = {
        "source_dt": source_dt,
        "start": start,
        "stop": stop,
        "release": release,
        "detrend": detrend,
    }
    # A bad model directory stops everything, before any cluster.
    model = load_model(model_dir, expect_digest=expect_digest)
    if emulated:
        require_emulator(model)  # refused here, not once per record
    client: Any = None
    bar = progress_bar(progress, total=len(records), desc="realize", unit="record")
    pool: ProcessPoolExecutor | None = None
    pending: deque[tuple[str, Future[dict[str, Any]]] | dict[str, Any]] = deque()
    try:
        client = connect_scheduler(scheduler)
        source = _ModelSource.of(model, carry_files=client is not None)
        _PROCESS_MODELS.setdefault(source.key, (model, None))  # loaded once here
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
                response = _read(name, model, reading)
            except Exception as error:  # noqa: BLE001 - a MemoryError too: the rest go on
                pending.append({"response": name, "error": _message(error)})
            else:
                if submit is None:
                    pending.append(_realize_one(source, name, response, options, False))
                else:
                    future = submit(_realize_one, shared, name, response, options, True, source.key)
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
