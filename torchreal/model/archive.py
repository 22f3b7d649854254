"""The classifier's programs: exported (``torch.export``, TorchScript) and checked before loading.

A model directory carries the classifier as a ``torch.export`` program (``model.pt2``), its scores
and projected features as another (``model_scores.pt2``), and TorchScript files. A program archive
is a zip file; :func:`check_archive` refuses one that holds anything ``torch.export.load`` would
unpickle (a pickled weight or constant, a custom object), so loading a model runs no code of the
file's.

The programs carry no path of the checkout that wrote them: the exported graph's stack traces
(``File "/home/.../torchreal/nn/classifier.py", line ...``) are dropped before it is saved, and
TorchScript's debug records (``*.debug_pkl``: each source range with its file's absolute name)
are left out of its archive. Two checkouts at one commit then write byte-identical programs.
A TorchScript error still shows the line of the program's own code that raised it.

An archive is bounded before anything of it is decompressed: each entry at most
:data:`MAX_ENTRY_BYTES` and all together at most :data:`MAX_ARCHIVE_BYTES` as its headers
declare them, and :func:`check_archive` then reads every entry, stopping at the bound, so an
entry whose header understates it (a zip bomb) is refused too, by its name and the bound.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import re
import threading
import warnings
import zipfile
import zlib
from pathlib import Path
from typing import IO

import torch
from torch import Tensor, nn

from torchreal._io import atomic_write
from torchreal.model.manifest import ModelDirectoryError
from torchreal.nn import RealizationClassifier

__all__ = [
    "MAX_ARCHIVE_BYTES",
    "MAX_ENTRY_BYTES",
    "ScoresAndFeatures",
    "check_archive",
    "export_program",
    "input_spec",
    "load_program",
    "output_count",
    "save_script",
]

_MAX_BATCH = 65536

MAX_ENTRY_BYTES = 256 << 20
"""The largest uncompressed entry of a program archive, bytes."""
MAX_ARCHIVE_BYTES = 1 << 30
"""The largest uncompressed total of a program archive's entries, bytes."""
_CHUNK = 1 << 20


class ScoresAndFeatures(nn.Module):
    """Responses (B, T) -> (class scores (B, C), projected features (B, m)), for export."""

    def __init__(self, classifier: RealizationClassifier) -> None:
        super().__init__()
        self.classifier = classifier

    def forward(self, responses: Tensor) -> tuple[Tensor, Tensor]:
        """(class scores (B, C), projected features (B, m)) of the responses (B, T)."""
        embedded = self.classifier.embed(responses)
        return self.classifier.similarity.class_scores(embedded), embedded


def export_program(module: nn.Module, num_samples: int, path: Path) -> None:
    """Write ``module`` as a ``torch.export`` program of (B, num_samples) float32 responses.

    The batch size B is dynamic, 1 to 65536; the archive holds nothing pickled.
    """
    batch = torch.export.Dim("batch", min=1, max=_MAX_BATCH)
    example = torch.zeros(2, num_samples, dtype=torch.float32)
    program = torch.export.export(module, (example,), dynamic_shapes=({0: batch},))
    program.example_inputs = None  # nothing pickled in the archive (see check_archive)
    for module in program.graph_module.modules():
        if isinstance(module, torch.fx.GraphModule):
            for node in module.graph.nodes:
                node.meta.pop("stack_trace", None)  # absolute source paths of this checkout
    # The serializer warns that it cannot tell the element type of an empty list argument
    # ("Unsure how to serialize the given empty list"); the program round-trips all the same,
    # which save_model checks on every save.
    serializer = logging.getLogger("torch._export.serde.serialize")
    level = serializer.level
    serializer.setLevel(logging.ERROR)
    try:
        atomic_write(path, lambda file: torch.export.save(program, file))
    finally:
        serializer.setLevel(level)


_EXPORT_LOAD = threading.Lock()
"""``torch.export.load`` keeps its deserializer in a global (two at once fail with
"_CURRENT_DESERIALIZER is already set"): a load_model in one thread and a save_model's
round-trip check in another take turns."""


def save_script(module: nn.Module, path: Path) -> None:
    """Write ``module`` in TorchScript, without the debug records that name its source files."""
    scripted = torch.jit.script(module)
    buffer = io.BytesIO()
    torch.jit.save(scripted, buffer)
    atomic_write(path, lambda file: _without_debug_records(buffer, file))


def _without_debug_records(archive: io.BytesIO, out: IO[bytes]) -> None:
    """Copy a TorchScript archive to ``out`` less its ``.debug_pkl`` entries, stored, undated.

    The archive's ``.data/serialization_id`` is a checksum of every entry written, the debug
    records included; the copy's is the same kind of number (40 decimal digits) computed from
    the entries it keeps, so it too is the same for two checkouts.
    """
    with zipfile.ZipFile(archive) as source:
        entries = [
            (entry.filename, source.read(entry))
            for entry in source.infolist()
            if not entry.filename.endswith(".debug_pkl")
        ]
    digest = hashlib.sha256()
    for name, data in entries:
        if not name.endswith(".data/serialization_id"):
            digest.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    identity = str(int(digest.hexdigest()[:32], 16)).zfill(40).encode()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as copy:
        for name, data in entries:
            kept = identity if name.endswith(".data/serialization_id") else data
            copy.writestr(zipfile.ZipInfo(name), kept)


# Entries of a torch.export archive: anything else (a pickled weight or constant, a custom
# object, the legacy single-file weights) would be unpickled by torch.export.load.
_ARCHIVE_ENTRY = re.compile(
    r"[^/]+/(archive_format|archive_version|byteorder|\.data/version|\.data/serialization_id"
    r"|models/model\.json|data/weights/model_weights_config\.json|data/weights/weight_\d+"
    r"|data/constants/model_constants_config\.json|data/constants/tensor_\d+"
    r"|data/sample_inputs/model\.pt)"
)


def check_archive(path: Path, data: bytes | None = None) -> None:
    """Refuse a program archive that holds anything ``torch.export.load`` would unpickle.

    Args:
        path: the archive, or only its name when ``data`` is given.
        data: the archive's bytes, already read (and checked against the manifest).

    Raises:
        ModelDirectoryError: not a zip file, an entry torch.export would unpickle, an entry or
            the whole larger uncompressed than :data:`MAX_ENTRY_BYTES` or
            :data:`MAX_ARCHIVE_BYTES` (declared or read), or a damaged entry; the message
            names the file and the entry.
    """
    try:
        archive = zipfile.ZipFile(path if data is None else io.BytesIO(data))
    except zipfile.BadZipFile as error:
        raise ModelDirectoryError(f"{path.name}: not a torch.export archive ({error})") from None
    with archive:
        entries = archive.infolist()
        for entry in entries:
            if not _ARCHIVE_ENTRY.fullmatch(entry.filename):
                raise ModelDirectoryError(
                    f"{path.name}: unexpected archive entry {entry.filename!r}; torch.export "
                    "would unpickle it, so it is not loaded"
                )
        _check_declared_sizes(path.name, entries)
        total = 0
        for entry in entries:
            content = _read_entry(path.name, archive, entry, MAX_ARCHIVE_BYTES - total)
            total += len(content)
            _check_entry(path.name, entry.filename, content)


def _check_declared_sizes(name: str, entries: list[zipfile.ZipInfo]) -> None:
    """Refuse entries whose headers declare more than the bounds, before decompressing any."""
    total = 0
    for entry in entries:
        if entry.file_size > MAX_ENTRY_BYTES:
            raise ModelDirectoryError(
                f"{name}: archive entry {entry.filename!r} declares {entry.file_size} bytes "
                f"uncompressed, more than the {MAX_ENTRY_BYTES} an entry may hold; not read"
            )
        total += entry.file_size
    if total > MAX_ARCHIVE_BYTES:
        raise ModelDirectoryError(
            f"{name}: its entries declare {total} bytes uncompressed, more than the "
            f"{MAX_ARCHIVE_BYTES} an archive may hold; not read"
        )


def _read_entry(name: str, archive: zipfile.ZipFile, entry: zipfile.ZipInfo, room: int) -> bytes:
    """An entry's bytes, read in chunks and refused past its bound or the archive's ``room``."""
    limit = min(MAX_ENTRY_BYTES, room)
    chunks, size = [], 0
    try:
        with archive.open(entry) as file:
            while chunk := file.read(_CHUNK):
                size += len(chunk)
                if size > limit:
                    bound = (
                        f"the {MAX_ENTRY_BYTES} an entry may hold"
                        if limit == MAX_ENTRY_BYTES
                        else f"the {MAX_ARCHIVE_BYTES} the archive may hold in all"
                    )
                    raise ModelDirectoryError(
                        f"{name}: archive entry {entry.filename!r} decompresses to more than "
                        f"{bound}; not read further"
                    )
                chunks.append(chunk)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as error:
        raise ModelDirectoryError(
            f"{name}: archive entry {entry.filename!r} is damaged ({error})"
        ) from None
    return b"".join(chunks)


def _check_entry(name: str, entry: str, content: bytes) -> None:
    """Refuse an entry's content that torch.export would unpickle."""
    if entry.endswith("_config.json"):
        try:
            config = json.loads(content).get("config", {})
        except (ValueError, AttributeError) as error:
            raise ModelDirectoryError(f"{name}: {entry!r} is not a JSON object ({error})") from None
        for key, item in config.items():
            pickled = not isinstance(item, dict) or item.get("use_pickle", True)
            if pickled or not str(item.get("path_name", "")).startswith(("weight_", "tensor_")):
                raise ModelDirectoryError(f"{name}: {key!r} is stored pickled; not loaded")
    if entry.endswith("sample_inputs/model.pt") and content:
        try:  # weights_only: the restricted unpickler that cannot run code
            torch.load(io.BytesIO(content), weights_only=True)
        except Exception as error:  # noqa: BLE001 - any failure means: do not load
            raise ModelDirectoryError(
                f"{name}: its sample inputs are not plain tensors ({error})"
            ) from None


def load_program(path: Path, data: bytes | None = None) -> torch.export.ExportedProgram:
    """Load a program archive that :func:`check_archive` accepts.

    Args:
        path: the archive, or only its name when ``data`` is given.
        data: the archive's bytes, already read: checked and loaded, the file not read again.
    """
    check_archive(path, data)
    try:
        with _EXPORT_LOAD, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return torch.export.load(path if data is None else io.BytesIO(data))
    except Exception as error:  # noqa: BLE001 - torch raises many kinds for a bad archive
        raise ModelDirectoryError(f"{path.name}: cannot load the program ({error})") from None


def input_spec(program: torch.export.ExportedProgram) -> tuple[int, torch.dtype]:
    """The record length and dtype of a program's one input."""
    names = program.graph_signature.user_inputs
    for node in program.graph.nodes:
        if node.op == "placeholder" and node.name in names:
            value = node.meta["val"]
            return int(value.shape[-1]), value.dtype
    raise ModelDirectoryError("the program has no input")


def output_count(program: torch.export.ExportedProgram) -> int:
    """How many outputs a program answers with (1: classes; 2: scores and features)."""
    return len(program.graph_signature.user_outputs)
