"""A model directory's file names and its manifest: what every file must be, and the check of it.

The manifest (``manifest.json``) names the format (:data:`FORMAT`) and lists every file with its
size and SHA-256; :func:`verify_files` checks the files against it. A file that fails, or a
field that disagrees with the manifest, raises :class:`ModelDirectoryError` naming both.

Every JSON file is read with :func:`read_json`: at most :data:`MAX_JSON_BYTES` bytes, nested at
most :data:`MAX_JSON_DEPTH` deep (counted before parsing, so a deep file is refused by name
rather than ending in a ``RecursionError``), and with no ``NaN`` or ``Infinity`` constant. A
model directory holds no symbolic link: a file it reads is its own.

:func:`verified_contents` reads each listed file once, at most :data:`MAX_FILE_BYTES` of it,
checks its size and SHA-256 on the bytes it read, and returns those bytes: the loader parses
them, never the file again, so a file changed between the check and its use is not used.
"""

from __future__ import annotations

import errno
import glob
import hashlib
import json
import math
import os
import re
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from torchreal._io import atomic_write

__all__ = [
    "CALIBRATION",
    "EMULATOR",
    "EMULATOR_ARRAYS",
    "FORMAT",
    "MANIFEST",
    "MAX_JSON_BYTES",
    "MAX_FILE_BYTES",
    "MAX_JSON_DEPTH",
    "PARTITION",
    "PROGRAM",
    "REQUIRED",
    "SCORES_PROGRAM",
    "SCRIPT",
    "STRUCTURE",
    "ModelDirectoryError",
    "agree",
    "emulator_mismatch",
    "manifest_digest",
    "manifest_field",
    "parse_json",
    "read_json",
    "read_json_bytes",
    "refuse_link",
    "sha256",
    "verified_contents",
    "verified_manifest",
    "verify_files",
    "write_json",
]

FORMAT = "torchreal.model/1"
MANIFEST = "manifest.json"
PROGRAM = "model.pt2"
SCORES_PROGRAM = "model_scores.pt2"
SCRIPT = "model.pt"
PARTITION = "partition.json"
CALIBRATION = "calibration.json"
STRUCTURE = "structure.json"
REQUIRED = (PROGRAM, SCORES_PROGRAM, SCRIPT, PARTITION, CALIBRATION, STRUCTURE)
EMULATOR = "emulator.npz"
"""Optional: the training patterns and their responses' principal components, from which
:class:`~torchreal.evaluation.emulated.EmulatedLikelihood` is built (no pickled object)."""
EMULATOR_ARRAYS = ("patterns", "mean", "basis", "components")
"""The arrays of :data:`EMULATOR`, in the order :func:`emulator_mismatch` reads them."""

MAX_JSON_BYTES = 16 << 20
"""The largest JSON file a model directory may hold, bytes (its MJCF text is the bulk)."""
MAX_JSON_DEPTH = 64
"""The deepest nesting of arrays and objects in a model directory's JSON file."""
MAX_FILE_BYTES = 1 << 30
"""The largest file a model directory may list, bytes: each is read whole into memory."""

# Never through a link; not inherited by child processes.
_READ = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
_READ |= getattr(os, "O_BINARY", 0)

# A JSON string (skipped when counting the nesting) or one bracket.
_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]')


class ModelDirectoryError(ValueError):
    """A model directory is missing a file, or a file does not match the manifest or itself."""


def sha256(path: Path) -> str:
    """The SHA-256 of the file at ``path``, in hex."""
    digest = hashlib.sha256()
    with path.open("rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented JSON with sorted keys, atomically."""
    text = json.dumps(data, indent=1, sort_keys=True)
    return atomic_write(path, lambda file: file.write(text.encode()))


def emulator_mismatch(
    arrays: Mapping[str, Any], knots: int, samples: int | None = None
) -> tuple[str, list[int], list[int]] | None:
    """The first of the emulator's arrays whose shape disagrees, ``(name, shape, expected)``.

    ``patterns`` ``(N, knots)``, ``mean`` ``(T,)``, ``basis`` ``(r, T)`` and ``components``
    ``(N, r)`` with N, r >= 1; T is ``samples`` where given (a manifest's), else the mean's.
    None where every shape agrees.
    """
    shapes = [tuple(np.shape(arrays[name])) for name in EMULATOR_ARRAYS]
    n, r = shapes[3] if len(shapes[3]) == 2 else (-1, -1)
    t = samples if samples is not None else (shapes[1][0] if len(shapes[1]) == 1 else -1)
    expected = [(n, knots), (t,), (r, t), (n, r)]
    for name, shape, want in zip(EMULATOR_ARRAYS, shapes, expected, strict=True):
        if shape != want or n < 1 or r < 1:
            return name, list(shape), list(want)
    return None


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"the constant {name} is not a JSON number")


def _depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in JSON ``text``, strings skipped."""
    depth = deepest = 0
    for token in _JSON_TOKEN.findall(text):
        if token in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif token in "]}":
            depth -= 1
    return deepest


def read_json(path: Path) -> Any:
    """Read a model directory's JSON file, bounded in size and depth, with no NaN or Infinity.

    Raises:
        ModelDirectoryError: a symbolic link, a file over :data:`MAX_JSON_BYTES`, nested deeper
            than :data:`MAX_JSON_DEPTH`, not UTF-8 JSON, or holding ``NaN``/``Infinity``; the
            message names the file.
    """
    return read_json_bytes(path)[1]


def read_json_bytes(path: Path) -> tuple[bytes, Any]:
    """A model directory's JSON file as bytes and as data, read once (see :func:`read_json`)."""
    data = _read_own_file(path, MAX_JSON_BYTES)
    return data, parse_json(data, path.name)


def parse_json(data: bytes, where: str) -> Any:
    """JSON ``data`` already read, bounded as :func:`read_json` bounds a file named ``where``."""
    if len(data) > MAX_JSON_BYTES:
        raise ModelDirectoryError(f"{where}: larger than {MAX_JSON_BYTES} bytes; not read")
    try:
        text = data.decode("utf-8")
        if _depth(text) > MAX_JSON_DEPTH:
            raise ValueError(f"nested deeper than {MAX_JSON_DEPTH} levels")
        return json.loads(text, parse_constant=_refuse_constant)
    except (ValueError, UnicodeDecodeError) as error:  # JSONDecodeError is a ValueError
        raise ModelDirectoryError(f"{where}: not a JSON file ({error})") from None


def _read_own_file(path: Path, limit: int) -> bytes:
    """At most ``limit + 1`` bytes of the regular file at ``path``, opened once, not via a link.

    Raises:
        ModelDirectoryError: ``path`` is a symbolic link or not a regular file.
        FileNotFoundError: nothing is at ``path``.
    """
    refuse_link(path)
    try:
        fd = os.open(path, _READ)
    except OSError as error:
        if error.errno == errno.ELOOP:  # made a link since the check above
            refuse_link(path)
        raise
    with os.fdopen(fd, "rb") as file:
        if not stat.S_ISREG(os.fstat(file.fileno()).st_mode):
            raise ModelDirectoryError(f"{path.name}: not a regular file")
        return file.read(limit + 1)


def refuse_link(path: Path) -> None:
    """Refuse ``path`` when it is a symbolic link: a model directory reads only its own files."""
    if path.is_symlink():
        raise ModelDirectoryError(
            f"{path.name}: a symbolic link; a model directory holds its own files, not links"
        )


def manifest_digest(directory: str | os.PathLike[str]) -> str:
    """The SHA-256 of a model directory's ``manifest.json``, in hex: the model's identity.

    The manifest holds every other file's SHA-256, so this one digest pins all of them.
    """
    path = Path(directory) / MANIFEST
    refuse_link(path)
    return sha256(path)


def manifest_field(manifest: dict[str, Any], name: str, kind: type) -> Any:
    """The manifest's field ``name``, which must be of type ``kind`` (a bool is no int)."""
    value = manifest.get(name)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise ModelDirectoryError(
            f"{MANIFEST}: field {name} must be {kind.__name__}, received {value!r}"
        )
    return value


def agree(file: str, name: str, value: Any, expected: Any) -> None:
    """Refuse ``file``'s field ``name`` when it differs from the manifest's (floats to 1e-12)."""
    same = (
        math.isclose(value, expected, rel_tol=1e-12)
        if isinstance(value, float)
        else (value == expected)
    )
    if not same:
        raise ModelDirectoryError(
            f"{file}: field {name} is {value!r}, the manifest says {expected!r}"
        )


def verify_files(directory: str | os.PathLike[str]) -> dict[str, Any]:
    """Check a model directory's files against its manifest; return the manifest.

    Raises:
        FileNotFoundError: no directory, or no manifest in it.
        ModelDirectoryError: as :func:`verified_manifest`.
    """
    return verified_manifest(directory)[0]


def verified_manifest(directory: str | os.PathLike[str]) -> tuple[dict[str, Any], str]:
    """Check a model directory's files against its manifest: the manifest and its digest.

    The digest (:func:`manifest_digest`) is of the very bytes the manifest was read from.

    Raises:
        FileNotFoundError: no directory, or no manifest in it.
        ModelDirectoryError: as :func:`verified_contents`.
    """
    manifest, digest, _ = verified_contents(directory)
    return manifest, digest


def verified_contents(
    directory: str | os.PathLike[str],
) -> tuple[dict[str, Any], str, dict[str, bytes]]:
    """The manifest, its digest and every file it lists, each read once and checked.

    Each file is read once (not through a link, at most :data:`MAX_FILE_BYTES`), and its size
    and SHA-256 are checked on the bytes read; the caller parses those bytes, not the file.

    Returns:
        The manifest's fields, the SHA-256 of its bytes in hex, and ``{name: bytes}`` of every
        file it lists.

    Raises:
        FileNotFoundError: no directory, or no manifest in it.
        ModelDirectoryError: another format, a required file not listed, a listed file
            missing, a link or not a regular file, larger than :data:`MAX_FILE_BYTES`, or
            whose size or SHA-256 differs from the manifest's.
    """
    directory = Path(directory)
    if not directory.is_dir():
        aside = sorted(directory.parent.glob(f".{glob.escape(directory.name)}.*.old"))
        hint = (
            f" (an interrupted save left the last model at {str(aside[-1])!r}; the next save "
            "to this directory puts it back)"
            if aside
            else ""
        )
        raise FileNotFoundError(f"no model directory at {str(directory)!r}{hint}")
    path = directory / MANIFEST
    refuse_link(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"model directory {str(directory)!r} has no {MANIFEST}: it is not a model directory "
            "or was written by an older torchreal (run the training job again)"
        )
    data, manifest = read_json_bytes(path)
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        found = manifest.get("format") if isinstance(manifest, dict) else None
        raise ModelDirectoryError(f"{MANIFEST}: field format is {found!r}, expected {FORMAT!r}")
    files = manifest_field(manifest, "files", dict)
    for name in REQUIRED:
        if name not in files:
            raise ModelDirectoryError(f"{MANIFEST}: field files does not list {name}")
    contents = {}
    for name, entry in files.items():
        if Path(name).name != name or name in (".", "..") or not isinstance(entry, dict):
            raise ModelDirectoryError(f"{MANIFEST}: malformed entry for {name!r} in files")
        size = entry.get("bytes")
        if not isinstance(size, int) or isinstance(size, bool) or not 0 <= size <= MAX_FILE_BYTES:
            raise ModelDirectoryError(
                f"{MANIFEST}: files.{name}.bytes must be a size of at most {MAX_FILE_BYTES} "
                f"bytes, received {size!r}"
            )
        try:
            content = _read_own_file(directory / name, size)
        except FileNotFoundError:
            raise ModelDirectoryError(f"{name}: missing (the manifest lists it)") from None
        if len(content) != size:
            found = f"{len(content)}" if len(content) <= size else f"more than {size}"
            raise ModelDirectoryError(
                f"{name}: {found} bytes, the manifest says {size} (truncated or replaced)"
            )
        if hashlib.sha256(content).hexdigest() != entry.get("sha256"):
            raise ModelDirectoryError(
                f"{name}: its SHA-256 does not match the manifest's (the file was altered)"
            )
        contents[name] = content
    for name in ("num_samples", "num_classes", "num_knots"):
        manifest_field(manifest, name, int)
    manifest_field(manifest, "dt", float)
    manifest_field(manifest, "structure_fingerprint", str)
    return manifest, hashlib.sha256(data).hexdigest(), contents
