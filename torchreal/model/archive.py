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
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import re
import warnings
import zipfile
from pathlib import Path
from typing import IO

import torch
from torch import Tensor, nn

from torchreal._io import atomic_write
from torchreal.model.manifest import ModelDirectoryError
from torchreal.nn import RealizationClassifier

__all__ = [
    "ScoresAndFeatures",
    "check_archive",
    "export_program",
    "input_spec",
    "load_program",
    "output_count",
    "save_script",
]

_MAX_BATCH = 65536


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


def check_archive(path: Path) -> None:
    """Refuse a program archive that holds anything ``torch.export.load`` would unpickle."""
    try:
        archive = zipfile.ZipFile(path)
    except zipfile.BadZipFile as error:
        raise ModelDirectoryError(f"{path.name}: not a torch.export archive ({error})") from None
    with archive:
        for name in archive.namelist():
            if not _ARCHIVE_ENTRY.fullmatch(name):
                raise ModelDirectoryError(
                    f"{path.name}: unexpected archive entry {name!r}; torch.export would "
                    "unpickle it, so it is not loaded"
                )
            if name.endswith("_config.json"):
                config = json.loads(archive.read(name)).get("config", {})
                for key, entry in config.items():
                    pickled = entry.get("use_pickle", True)
                    if pickled or not str(entry.get("path_name", "")).startswith(
                        ("weight_", "tensor_")
                    ):
                        raise ModelDirectoryError(
                            f"{path.name}: {key!r} is stored pickled; not loaded"
                        )
            if name.endswith("sample_inputs/model.pt") and archive.getinfo(name).file_size:
                try:  # weights_only: the restricted unpickler that cannot run code
                    torch.load(io.BytesIO(archive.read(name)), weights_only=True)
                except Exception as error:  # noqa: BLE001 - any failure means: do not load
                    raise ModelDirectoryError(
                        f"{path.name}: its sample inputs are not plain tensors ({error})"
                    ) from None


def load_program(path: Path) -> torch.export.ExportedProgram:
    """Load a program archive that :func:`check_archive` accepts."""
    check_archive(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return torch.export.load(path)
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
