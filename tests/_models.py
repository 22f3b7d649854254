"""A real model directory, written the way the training job writes one, from a small dichotomy."""

import hashlib
import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

import torch

from benchmarks._models import write_small_model
from torchreal.patterns import Dichotomy
from torchreal.sim import Structure, StructureDescription

STATION_SAMPLES = 800
"""The record length of the model tests' station: 8 s, enough for the 256-point log-power decay."""

# What this process has written, by its arguments: test modules asking for the same model get a
# copy of the first one's directory (the build is deterministic) instead of a rebuild.
_WRITTEN: dict[tuple[str, int, int], tuple[Path, tuple[Dichotomy, torch.nn.Module, Structure]]] = {}


def write_model_dir(
    directory: Path, description: StructureDescription, *, regions: int = 4, samples: int = 16
) -> tuple[Dichotomy, torch.nn.Module, Structure]:
    """Design ``regions`` classes, fit a one-exemplar classifier, save the model directory."""
    key = (json.dumps(description.to_dict(), sort_keys=True), regions, samples)
    if key in _WRITTEN:
        source, built = _WRITTEN[key]
        shutil.copytree(source, directory, dirs_exist_ok=True)
        return built
    built = _write(directory, description, regions=regions, samples=samples)
    pristine = Path(tempfile.mkdtemp(prefix="torchreal-model-")) / "model"
    shutil.copytree(directory, pristine)  # kept apart from the tests' edits
    _WRITTEN[key] = (pristine, built)
    return built


def _write(
    directory: Path, description: StructureDescription, *, regions: int, samples: int
) -> tuple[Dichotomy, torch.nn.Module, Structure]:
    return write_small_model(directory, description, regions=regions, samples=samples, nthread=2)


def station_model(tmp_path_factory: Any) -> dict[str, Any]:
    """The model tests' station model directory, written under ``tmp_path_factory``.

    Returns:
        ``dir`` (the directory), ``designed`` (its dichotomy), ``classifier`` and ``structure``.
    """
    torch.set_num_threads(1)
    directory = tmp_path_factory.mktemp("model")
    description = StructureDescription.station(duration=STATION_SAMPLES * 0.01)
    designed, classifier, structure = write_model_dir(directory, description)
    return {
        "dir": directory,
        "designed": designed,
        "classifier": classifier,
        "structure": structure,
    }


def reseal(directory: Path, name: str) -> None:
    """Update the manifest's entry for ``name`` after a deliberate edit, as a forger would."""
    manifest = json.loads((directory / "manifest.json").read_text())
    data = (directory / name).read_bytes()
    manifest["files"][name] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    (directory / "manifest.json").write_text(json.dumps(manifest))
