"""An on-disk cache of simulated responses: keyed, written atomically, resumable, validated."""

from __future__ import annotations

import hashlib
import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from torchreal._io import save_npz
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


def _checksum(responses: NDArray[np.float64]) -> str:
    return hashlib.sha256(np.ascontiguousarray(responses).tobytes()).hexdigest()


class ResponseCache:
    """Simulated responses of one structure to a set of patterns, kept in ``directory``.

    The finished file is ``responses-<key>.npz``; while a long batch runs, the blocks done so far
    sit in ``responses-<key>.partial.npz``, rewritten atomically after each block, so an
    interrupted run resumes where it stopped. Every file carries its key and the SHA-256 of its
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

    def _read(self, path: Path, key: str, num_samples: int) -> NDArray[np.float64] | None:
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as file:
                stored_key, checksum = str(file["key"]), str(file["checksum"])
                responses = np.asarray(file["responses"], dtype=np.float64)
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
            or _checksum(responses) != checksum
        ):
            warnings.warn(
                f"{path}: cache does not match its checksum (truncated or altered); rebuilding",
                CacheWarning,
                stacklevel=3,
            )
            return None
        return responses

    def _write(self, path: Path, key: str, responses: NDArray[np.float64]) -> None:
        save_npz(
            path, key=np.array(key), checksum=np.array(_checksum(responses)), responses=responses
        )

    def simulate(
        self, structure: Structure, patterns: NDArray[np.float64], *, progress: bool = False
    ) -> NDArray[np.float64]:
        """The responses (N, T) of ``structure`` to ``patterns`` (N, K), from disk when cached."""
        key = cache_key(structure, patterns)
        final, partial = self.paths(key)
        done = self._read(final, key, structure.num_samples)
        if done is not None and done.shape[0] == patterns.shape[0]:
            return done
        done = self._read(partial, key, structure.num_samples)
        responses = np.empty((patterns.shape[0], structure.num_samples))
        start = 0
        if done is not None:
            start = min(done.shape[0], patterns.shape[0])
            responses[:start] = done[:start]
        bar = progress_bar(progress, total=patterns.shape[0], desc="simulate (cached)")
        bar.update(start)
        try:
            for begin in range(start, patterns.shape[0], self.block):
                end = min(begin + self.block, patterns.shape[0])
                responses[begin:end] = structure.simulate(patterns[begin:end])
                bar.update(end - begin)
                if end < patterns.shape[0]:
                    self._write(partial, key, responses[:end])
        finally:
            bar.close()
        self._write(final, key, responses)
        partial.unlink(missing_ok=True)
        return responses
