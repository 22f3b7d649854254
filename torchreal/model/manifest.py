"""A model directory's file names and its manifest: what every file must be, and the check of it.

The manifest (``manifest.json``) names the format (:data:`FORMAT`) and lists every file with its
size and SHA-256; :func:`verify_files` checks the files against it. A file that fails, or a
field that disagrees with the manifest, raises :class:`ModelDirectoryError` naming both.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

from torchreal._io import atomic_write

__all__ = [
    "CALIBRATION",
    "FORMAT",
    "MANIFEST",
    "PARTITION",
    "PROGRAM",
    "REQUIRED",
    "SCORES_PROGRAM",
    "SCRIPT",
    "STRUCTURE",
    "ModelDirectoryError",
    "agree",
    "manifest_field",
    "read_json",
    "sha256",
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


def read_json(path: Path) -> Any:
    """Read the JSON file at ``path``; a file that is not JSON is a :class:`ModelDirectoryError`."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ModelDirectoryError(f"{path.name}: not a JSON file ({error})") from None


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
        ModelDirectoryError: another format, a required file not listed, a listed file
            missing, or a file whose size or SHA-256 differs from the manifest's.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise FileNotFoundError(f"no model directory at {str(directory)!r}")
    path = directory / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(
            f"model directory {str(directory)!r} has no {MANIFEST}: it is not a model directory "
            "or was written by an older torchreal (run the training job again)"
        )
    manifest = read_json(path)
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        found = manifest.get("format") if isinstance(manifest, dict) else None
        raise ModelDirectoryError(f"{MANIFEST}: field format is {found!r}, expected {FORMAT!r}")
    files = manifest_field(manifest, "files", dict)
    for name in REQUIRED:
        if name not in files:
            raise ModelDirectoryError(f"{MANIFEST}: field files does not list {name}")
    for name, entry in files.items():
        file = directory / name
        if Path(name).name != name or not isinstance(entry, dict):
            raise ModelDirectoryError(f"{MANIFEST}: malformed entry for {name!r} in files")
        if not file.is_file():
            raise ModelDirectoryError(f"{name}: missing (the manifest lists it)")
        if file.stat().st_size != entry.get("bytes"):
            raise ModelDirectoryError(
                f"{name}: {file.stat().st_size} bytes, the manifest says {entry.get('bytes')} "
                "(truncated or replaced)"
            )
        if sha256(file) != entry.get("sha256"):
            raise ModelDirectoryError(
                f"{name}: its SHA-256 does not match the manifest's (the file was altered)"
            )
    for name in ("num_samples", "num_classes", "num_knots"):
        manifest_field(manifest, name, int)
    manifest_field(manifest, "dt", float)
    manifest_field(manifest, "structure_fingerprint", str)
    return manifest
