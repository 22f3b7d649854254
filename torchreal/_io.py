"""Atomic file writes: a reader never sees a half-written file, an interruption loses nothing."""

from __future__ import annotations

import hashlib
import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np

# A new file only, never through a link; not inherited by child processes.
_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
_CREATE |= getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)


def _create_beside(path: Path) -> tuple[int, Path]:
    """Create a new empty file with a random name beside ``path``: its descriptor and path.

    The file is created with mode 0o666, which the kernel narrows by the process's umask (and
    a directory's default ACL) as for a plain ``open()``: a model directory copied or shared
    reads like any other file. ``tempfile.mkstemp`` would make it private (0o600), and
    widening it afterwards needs the umask, which Python can read only by setting it, a
    change every other thread of the process would see while it lasts.
    """
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
        try:
            return os.open(tmp, _CREATE, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {path} after 100 tries")


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``write(file)`` on a temporary file beside ``path``, then rename it over ``path``.

    Safe to call from many threads at once: nothing process-wide (the umask) changes.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_beside(path)
    try:
        with os.fdopen(fd, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def save_npz(path: str | os.PathLike[str], **arrays: np.ndarray) -> Path:
    """Write arrays to an ``.npz`` file atomically (no pickled objects)."""
    return atomic_write(path, lambda file: np.savez(file, allow_pickle=False, **arrays))


def load_npz(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file (no pickled objects), the file closed whatever happens.

    Raises what :func:`numpy.load` raises on a damaged file (``OSError``, ``ValueError``,
    ``EOFError``, ``zipfile.BadZipFile``), and ``FileNotFoundError`` on a missing one.
    """
    # The file is opened here, not by np.load: when the archive is damaged, np.load's NpzFile
    # fails before it owns the file it opened and leaves it open (a ResourceWarning).
    with open(path, "rb") as handle, np.load(handle, allow_pickle=False) as file:
        return {name: file[name] for name in file.files}


def array_digest(arrays: dict[str, Any]) -> str:
    """SHA-256 over named arrays: each name, dtype, shape and bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()
