"""An on-disk cache of simulated responses: keyed, written atomically, resumable, validated."""

from __future__ import annotations

import hashlib
import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from torchreal._io import load_npz, save_npz
from torchreal._progress import progress_bar
from torchreal.sim.structure import Structure

__all__ = ["CacheWarning", "ResponseCache", "cache_key"]


class CacheWarning(UserWarning):
    """A cache file was unreadable or did not match its checksum, and is being rebuilt."""


def cache_key(structure: Structure, patterns: NDArray[np.float64]) -> str:
    """SHA-256 of the structure's fingerprint and the patterns (N, K)."""
    digest = hashlib.sha256(structure.fingerprint.encode())
    patterns = np.ascontiguousarray(patterns, dtype=np.float64)
    digest.update(repr(patterns.shape).encode())
    digest.update(patterns.tobytes())
    return digest.hexdigest()


def _checksum(responses: NDArray[np.float64], rows: NDArray[np.int64] | None = None) -> str:
    """SHA-256 of the responses, and of the rows they are when a file names them."""
    digest = hashlib.sha256(np.ascontiguousarray(responses).tobytes())
    if rows is not None:
        digest.update(np.ascontiguousarray(rows, dtype=np.int64).tobytes())
    return digest.hexdigest()


class ResponseCache:
    """Simulated responses of one structure to a set of patterns, kept in ``directory``.

    The finished file is ``responses-<key>.npz``; while a long batch runs, the chunks done so far
    sit in ``responses-<key>.partial.npz`` with the rows they are, rewritten atomically after
    each ``block`` patterns and when the run fails, so an interrupted run (a killed job, a lost
    cluster) resumes with only what is missing. Every file carries its key and the SHA-256 of its
    responses, checked on load: a truncated, tampered or foreign file is reported with a
    :class:`CacheWarning` and rebuilt.

    Args:
        directory: where the files live (created when needed).
        block: patterns simulated between two partial saves.
    """

    def __init__(self, directory: str | os.PathLike[str], block: int = 64) -> None:
        self.directory = Path(directory)
        self.block = int(block)
        if self.block < 1:
            raise ValueError(f"block must be positive, got {block}")

    def paths(self, key: str) -> tuple[Path, Path]:
        """The finished and the partial file for ``key``."""
        stem = f"responses-{key[:32]}"
        return self.directory / f"{stem}.npz", self.directory / f"{stem}.partial.npz"

    def _read(
        self, path: Path, key: str, num_samples: int, num_rows: int
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]] | None:
        """The rows a file holds (of ``num_rows``) and their responses; None when damaged."""
        if not path.exists():
            return None
        try:
            file = load_npz(path)
            stored_key, checksum = str(file["key"]), str(file["checksum"])
            responses = np.asarray(file["responses"], dtype=np.float64)
            # A partial file names its rows (chunks finish in any order on a cluster); an
            # older one, and a finished file, hold the first rows.
            rows = np.asarray(file["rows"], dtype=np.int64) if "rows" in file else None
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            warnings.warn(
                f"{path}: unreadable cache ({error}); rebuilding", CacheWarning, stacklevel=3
            )
            return None
        if stored_key != key:
            warnings.warn(
                f"{path}: cache of other patterns or model; rebuilding", CacheWarning, stacklevel=3
            )
            return None
        if (
            responses.ndim != 2
            or responses.shape[1] != num_samples
            or (rows is not None and rows.shape != responses.shape[:1])
            or _checksum(responses, rows) != checksum
        ):
            warnings.warn(
                f"{path}: cache does not match its checksum (truncated or altered); rebuilding",
                CacheWarning,
                stacklevel=3,
            )
            return None
        if rows is None:
            rows = np.arange(responses.shape[0])
        if rows.size and (rows.min() < 0 or rows.max() >= num_rows):
            warnings.warn(
                f"{path}: rows outside the {num_rows} patterns; rebuilding",
                CacheWarning,
                stacklevel=3,
            )
            return None
        return rows, responses

    def _write(
        self,
        path: Path,
        key: str,
        responses: NDArray[np.float64],
        rows: NDArray[np.int64] | None = None,
    ) -> None:
        arrays = {"rows": rows} if rows is not None else {}
        save_npz(
            path,
            key=np.array(key),
            checksum=np.array(_checksum(responses, rows)),
            responses=responses,
            **arrays,
        )

    def simulate(
        self,
        structure: Structure,
        patterns: NDArray[np.float64],
        *,
        executor: object | None = None,
        progress: bool = False,
    ) -> NDArray[np.float64]:
        """The responses (N, T) of ``structure`` to ``patterns`` (N, K), from disk when cached.

        Only the patterns not yet on disk are simulated, on ``executor`` when given (see
        :meth:`~torchreal.sim.Structure.simulate`); the chunks done are saved every ``block``
        patterns, whatever order they finish in, and when the run stops on an error.
        """
        key = cache_key(structure, patterns)
        final, partial = self.paths(key)
        n = patterns.shape[0]
        read = self._read(final, key, structure.num_samples, n)
        if read is not None and read[1].shape[0] == n:
            return read[1]
        responses = np.empty((n, structure.num_samples))
        done = np.zeros(n, dtype=bool)
        read = self._read(partial, key, structure.num_samples, n)
        if read is not None:
            responses[read[0]] = read[1]
            done[read[0]] = True
        todo = np.flatnonzero(~done)
        bar = progress_bar(progress, total=n, desc="simulate (cached)")
        bar.update(int(done.sum()))
        unsaved = 0

        def save_partial() -> None:
            rows = np.flatnonzero(done)
            self._write(partial, key, responses[rows], rows)

        def keep(offset: int, block: NDArray[np.float64]) -> None:
            nonlocal unsaved
            rows = todo[offset : offset + block.shape[0]]
            responses[rows] = block
            done[rows] = True
            bar.update(block.shape[0])
            unsaved += block.shape[0]
            if unsaved >= self.block and not done.all():
                save_partial()
                unsaved = 0

        try:
            if todo.size:
                structure.simulate(patterns[todo], executor=executor, on_chunk=keep)
        except BaseException:
            if unsaved:
                save_partial()
            raise
        finally:
            bar.close()
        self._write(final, key, responses)
        partial.unlink(missing_ok=True)
        return responses
