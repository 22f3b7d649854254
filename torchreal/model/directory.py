r"""A trained model as a directory that travels: written, read and checked here, and only here.

A model directory holds

================== ===========================================================================
``model.pt2``      the classifier as a ``torch.export`` program: responses ``(B, T)`` float32
                   -> classes ``(B,)`` int64 (what :mod:`torchreal.inference.realization` runs)
``model_scores.pt2`` the same classifier's ``(class scores (B, C), projected features (B, m))``
``model.pt``       the classifier in TorchScript (``forward``, ``scores``, ``embed``)
``model_*.pt``     other variants in TorchScript (the job's ``model_faithful.pt``)
``partition.json`` the pattern classes: the split tree and the bounds, a few kilobytes
``calibration.json`` the record (``dt``, ``num_samples``), reject distance, temperature, scale
``structure.json`` the structure's description with its MJCF text: rebuild and re-simulate it
``manifest.json``  format version, versions, record length, dt, classes, the features'
                   options, the structure's fingerprint, and the size and SHA-256 of every
                   file above
================== ===========================================================================

:func:`load_model` checks all of it before answering: every file's size and SHA-256 against the
manifest, every JSON file field by field, each program's record length, dtype and class count
against the manifest, and that the program archives hold nothing that would be unpickled. Any
mismatch raises :class:`ModelDirectoryError` (a ``ValueError``) naming the file and the field.
Nothing here depends on the working directory or on a cache, so a directory copied to another
machine loads the same.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import math
import os
import re
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch
from torch import Tensor, nn

from torchreal._io import atomic_write
from torchreal.nn import RealizationClassifier
from torchreal.patterns import Partition
from torchreal.sim import Structure, StructureDescription

__all__ = [
    "FORMAT",
    "Calibration",
    "ModelDirectoryError",
    "TrainedModel",
    "as_model",
    "load_model",
    "save_model",
    "verify_files",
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
_MAX_BATCH = 65536


class ModelDirectoryError(ValueError):
    """A model directory is missing a file, or a file does not match the manifest or itself."""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("torchreal")
    except PackageNotFoundError:  # a checkout on sys.path, not installed
        return "unknown"


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _write_json(path: Path, data: Any) -> Path:
    text = json.dumps(data, indent=1, sort_keys=True)
    return atomic_write(path, lambda file: file.write(text.encode()))


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ModelDirectoryError(f"{path.name}: not a JSON file ({error})") from None


# -- calibration ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Calibration:
    r"""What the classifier expects of a record, and when to refuse or reject it.

    Attributes:
        dt: sampling interval of the responses, s.
        num_samples: samples per response.
        reject_distance: Euclidean distance from the projected features Y to the nearest
            exemplar, in projected feature units, above which a response fits no class well.
        num_classes: C.
        temperature: :math:`\sigma^2 > 0`, the within-class variance per projected dimension;
            probabilities are ``softmax(scores / temperature)``. Default 1.
        rms_min: the smallest rms of the calibration responses (0: no check).
        rms_max: the largest (inf: no check). A record whose rms lies more than a factor 1000
            outside ``[rms_min, rms_max]`` is refused as being in another unit or of another
            sensor, rather than classified.
    """

    dt: float
    num_samples: int
    reject_distance: float
    num_classes: int
    temperature: float = 1.0
    rms_min: float = 0.0
    rms_max: float = math.inf

    def __post_init__(self) -> None:
        checks = {
            "dt": math.isfinite(self.dt) and self.dt > 0,
            "num_samples": self.num_samples >= 1,
            "reject_distance": self.reject_distance >= 0,  # +inf allowed: never reject
            "num_classes": self.num_classes >= 1,
            "temperature": math.isfinite(self.temperature) and self.temperature > 0,
            "rms_min": math.isfinite(self.rms_min) and self.rms_min >= 0,
            "rms_max": self.rms_max >= self.rms_min,
        }
        for name, valid in checks.items():
            if not valid:
                raise ValueError(f"field {name} is out of range: {getattr(self, name)!r}")

    @classmethod
    def from_dict(cls, data: Any) -> Calibration:
        """Read the fields of ``calibration.json``, each checked."""
        if not isinstance(data, dict):
            raise ValueError("a calibration must be a JSON object")
        try:
            return cls(
                dt=float(data["dt"]),
                num_samples=int(data["num_samples"]),
                reject_distance=float(data["reject_distance"]),
                num_classes=int(data["num_classes"]),
                temperature=float(data.get("temperature", 1.0)),
                rms_min=float(data.get("rms_min", 0.0)),
                rms_max=float(data.get("rms_max", math.inf)),
            )
        except KeyError as error:
            raise ValueError(f"missing field {error.args[0]}") from None
        except (TypeError, ValueError) as error:
            raise ValueError(f"malformed field: {error}") from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Calibration:
        """Read and check a ``calibration.json``."""
        path = Path(path)
        try:
            return cls.from_dict(_read_json(path))
        except ValueError as error:
            raise ModelDirectoryError(f"{path.name}: {error}") from None

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready fields."""
        return {
            "dt": self.dt,
            "num_samples": self.num_samples,
            "reject_distance": self.reject_distance,
            "num_classes": self.num_classes,
            "temperature": self.temperature,
            "rms_min": self.rms_min,
            "rms_max": self.rms_max,
        }


# -- programs -------------------------------------------------------------------------------------


class _ScoresAndFeatures(nn.Module):
    """Responses (B, T) -> (class scores (B, C), projected features (B, m)), for export."""

    def __init__(self, classifier: RealizationClassifier) -> None:
        super().__init__()
        self.classifier = classifier

    def forward(self, responses: Tensor) -> tuple[Tensor, Tensor]:
        embedded = self.classifier.embed(responses)
        return self.classifier.similarity.class_scores(embedded), embedded


def _export(module: nn.Module, num_samples: int, path: Path) -> None:
    batch = torch.export.Dim("batch", min=1, max=_MAX_BATCH)
    example = torch.zeros(2, num_samples, dtype=torch.float32)
    program = torch.export.export(module, (example,), dynamic_shapes=({0: batch},))
    program.example_inputs = None  # nothing pickled in the archive (see _check_archive)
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


def _save_script(module: nn.Module, path: Path) -> None:
    scripted = torch.jit.script(module)
    atomic_write(path, lambda file: torch.jit.save(scripted, file))


# Entries of a torch.export archive: anything else (a pickled weight or constant, a custom
# object, the legacy single-file weights) would be unpickled by torch.export.load.
_ARCHIVE_ENTRY = re.compile(
    r"[^/]+/(archive_format|archive_version|byteorder|\.data/version|\.data/serialization_id"
    r"|models/model\.json|data/weights/model_weights_config\.json|data/weights/weight_\d+"
    r"|data/constants/model_constants_config\.json|data/constants/tensor_\d+"
    r"|data/sample_inputs/model\.pt)"
)


def _check_archive(path: Path) -> None:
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


def _load_program(path: Path) -> torch.export.ExportedProgram:
    _check_archive(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return torch.export.load(path)
    except Exception as error:  # noqa: BLE001 - torch raises many kinds for a bad archive
        raise ModelDirectoryError(f"{path.name}: cannot load the program ({error})") from None


def _input_spec(program: torch.export.ExportedProgram) -> tuple[int, torch.dtype]:
    """The record length and dtype of a program's one input."""
    names = program.graph_signature.user_inputs
    for node in program.graph.nodes:
        if node.op == "placeholder" and node.name in names:
            value = node.meta["val"]
            return int(value.shape[-1]), value.dtype
    raise ModelDirectoryError("the program has no input")


# -- the directory --------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrainedModel:
    """A loaded and verified model directory.

    Attributes:
        program: the ``torch.export`` classifier (``model.pt2``): ``(B, T)`` -> ``(B,)`` classes.
        scores_program: ``(B, T)`` -> ``((B, C) class scores, (B, m) projected features)``.
        exemplars: ``(n, m)`` the classifier's exemplars (from the program's weights).
        partition: the pattern classes.
        calibration: the record format, reject threshold, temperature and scale.
        structure: the structure's description (:meth:`build_structure` rebuilds it).
        manifest: the manifest's fields.
        directory: where it was loaded from.
    """

    program: nn.Module
    scores_program: nn.Module
    exemplars: Tensor
    partition: Partition
    calibration: Calibration
    structure: StructureDescription
    manifest: dict[str, Any] = field(repr=False)
    directory: Path

    @property
    def num_samples(self) -> int:
        """T, samples per record."""
        return self.calibration.num_samples

    @property
    def dt(self) -> float:
        """Sampling interval, s."""
        return self.calibration.dt

    @property
    def num_classes(self) -> int:
        """C."""
        return self.partition.num_classes

    @property
    def dtype(self) -> torch.dtype:
        """The dtype the programs compute in."""
        return self.exemplars.dtype

    @property
    def feature_options(self) -> dict[str, Any]:
        """The log-power features' options besides ``dt`` (``window``, ``left``, ...)."""
        return dict(self.manifest.get("features", {}))

    def build_structure(self, nthread: int | None = None) -> Structure:
        """Rebuild the structure the model was trained on, from this directory alone.

        Warns when its fingerprint differs from the manifest's (another MuJoCo version, say:
        the responses may then differ slightly from the ones the model was trained on).
        """
        structure = self.structure.build(nthread=nthread, where=STRUCTURE)
        if structure.fingerprint != self.manifest["structure_fingerprint"]:
            warnings.warn(
                f"{self.directory}: the rebuilt structure's fingerprint differs from the one "
                f"trained on (MuJoCo {mujoco.__version__} here, "
                f"{self.manifest.get('mujoco_version')} there)",
                stacklevel=2,
            )
        return structure


def _manifest_field(manifest: dict[str, Any], name: str, kind: type) -> Any:
    value = manifest.get(name)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise ModelDirectoryError(
            f"{MANIFEST}: field {name} must be {kind.__name__}, received {value!r}"
        )
    return value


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
    manifest = _read_json(path)
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        found = manifest.get("format") if isinstance(manifest, dict) else None
        raise ModelDirectoryError(f"{MANIFEST}: field format is {found!r}, expected {FORMAT!r}")
    files = _manifest_field(manifest, "files", dict)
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
        if _sha256(file) != entry.get("sha256"):
            raise ModelDirectoryError(
                f"{name}: its SHA-256 does not match the manifest's (the file was altered)"
            )
    for name in ("num_samples", "num_classes", "num_knots"):
        _manifest_field(manifest, name, int)
    _manifest_field(manifest, "dt", float)
    _manifest_field(manifest, "structure_fingerprint", str)
    return manifest


def _agree(file: str, name: str, value: Any, expected: Any) -> None:
    same = (
        math.isclose(value, expected, rel_tol=1e-12)
        if isinstance(value, float)
        else (value == expected)
    )
    if not same:
        raise ModelDirectoryError(
            f"{file}: field {name} is {value!r}, the manifest says {expected!r}"
        )


def as_model(model: str | os.PathLike[str] | TrainedModel) -> TrainedModel:
    """``model`` itself when already loaded, else :func:`load_model` of that directory."""
    return model if isinstance(model, TrainedModel) else load_model(model)


def load_model(model_dir: str | os.PathLike[str]) -> TrainedModel:
    """Load a model directory, verifying everything (see the module docstring).

    Args:
        model_dir: a directory written by :func:`save_model` (the training job's output).

    Returns:
        TrainedModel: the programs, the classes, the calibration and the structure.

    Raises:
        FileNotFoundError: no directory or no manifest.
        ModelDirectoryError: any file missing, altered or inconsistent, naming file and field.
    """
    directory = Path(model_dir)
    manifest = verify_files(directory)
    try:
        partition = Partition.load(directory / PARTITION)
    except ValueError as error:
        raise ModelDirectoryError(
            str(error).replace(str(directory / PARTITION), PARTITION)
        ) from None
    calibration = Calibration.load(directory / CALIBRATION)
    try:
        structure = StructureDescription.load(directory / STRUCTURE)
    except (ValueError, TypeError) as error:
        raise ModelDirectoryError(
            str(error).replace(str(directory / STRUCTURE), STRUCTURE)
        ) from None
    _agree(CALIBRATION, "dt", calibration.dt, manifest["dt"])
    _agree(CALIBRATION, "num_samples", calibration.num_samples, manifest["num_samples"])
    _agree(CALIBRATION, "num_classes", calibration.num_classes, manifest["num_classes"])
    _agree(PARTITION, "num_classes", partition.num_classes, manifest["num_classes"])
    _agree(PARTITION, "number of knots", partition.space.dim, manifest["num_knots"])
    if "knots" in structure.options:
        _agree(
            STRUCTURE, "options.knots", structure.options["knots"], partition.space.knots.tolist()
        )
    for name in ("dt", "duration"):
        if name in structure.options:
            value = float(structure.options[name])
            expected = manifest["dt"] if name == "dt" else manifest["dt"] * manifest["num_samples"]
            _agree(STRUCTURE, f"options.{name}", value, expected)
    programs = {}
    for name in (PROGRAM, SCORES_PROGRAM):
        program = _load_program(directory / name)
        length, dtype = _input_spec(program)
        _agree(name, "input length", length, manifest["num_samples"])
        _agree(name, "input dtype", str(dtype), manifest.get("dtype", "torch.float32"))
        labels = program.state_dict.get("similarity.exemplar_labels")
        if labels is None:
            labels = program.state_dict.get("classifier.similarity.exemplar_labels")
        if labels is None:
            raise ModelDirectoryError(f"{name}: no exemplar labels among its weights")
        _agree(name, "number of classes", int(labels.max()) + 1, manifest["num_classes"])
        programs[name] = program
    exemplars = programs[PROGRAM].state_dict["similarity.exemplars"].detach()
    return TrainedModel(
        program=programs[PROGRAM].module(),
        scores_program=programs[SCORES_PROGRAM].module(),
        exemplars=exemplars,
        partition=partition,
        calibration=calibration,
        structure=structure,
        manifest=manifest,
        directory=directory,
    )


def save_model(
    directory: str | os.PathLike[str],
    classifier: RealizationClassifier,
    *,
    partition: Partition,
    calibration: Calibration,
    structure: StructureDescription,
    fingerprint: str,
    others: dict[str, RealizationClassifier] | None = None,
    probe: Tensor | None = None,
    info: dict[str, Any] | None = None,
) -> Path:
    """Write a model directory, then load it back and check that it answers as ``classifier``.

    Every file is written atomically; the manifest goes last, so a directory interrupted while
    being written has no valid manifest and is refused rather than half-read.

    Args:
        directory: where to write (created; files of the same names are replaced).
        classifier: the fitted classifier; its features must hold the record length.
        partition: the pattern classes it classifies into.
        calibration: its calibration (``dt``, ``num_samples`` as the features').
        structure: the description of the structure it was trained on.
        fingerprint: that structure's :attr:`~torchreal.sim.Structure.fingerprint`.
        others: other variants, written as ``model_<name>.pt`` (TorchScript).
        probe: (N, T) responses on which the written programs must agree with ``classifier``.
        info: extra JSON-ready fields for the manifest (the variant's name, say).

    Returns:
        Path: ``directory``.

    Raises:
        ValueError: parts that do not agree (record length, classes, dt).
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    classifier = classifier.cpu().eval()
    num_samples = classifier.features.num_samples
    if num_samples is None:
        raise ValueError("classifier.features.num_samples is unset: fit it with fit_classifier")
    checks = {
        "calibration.num_samples": (calibration.num_samples, num_samples),
        "calibration.dt": (calibration.dt, classifier.features.dt),
        "calibration.num_classes": (calibration.num_classes, classifier.num_classes),
        "partition.num_classes": (partition.num_classes, classifier.num_classes),
    }
    for name, (value, expected) in checks.items():
        if value != expected:
            raise ValueError(f"{name} is {value!r}, the classifier's is {expected!r}")
    with torch.no_grad():
        _export(classifier, num_samples, out / PROGRAM)
        _export(_ScoresAndFeatures(classifier), num_samples, out / SCORES_PROGRAM)
    written = [PROGRAM, SCORES_PROGRAM]
    scripts = {SCRIPT: classifier} | {f"model_{n}.pt": c for n, c in (others or {}).items()}
    for name, module in scripts.items():
        _save_script(module.cpu().eval(), out / name)
        written.append(name)
    partition.save(out / PARTITION)
    _write_json(out / CALIBRATION, calibration.to_dict())
    structure.save(out / STRUCTURE)
    written += [PARTITION, CALIBRATION, STRUCTURE]
    manifest = {
        "format": FORMAT,
        "torchreal_version": _version(),
        "torch_version": torch.__version__,
        "mujoco_version": mujoco.__version__,
        "num_samples": int(num_samples),
        "dt": float(classifier.features.dt),
        "num_classes": int(classifier.num_classes),
        "num_knots": int(partition.space.dim),
        "dtype": str(classifier.projection.weight.dtype),
        "features": {
            name: getattr(classifier.features, name)
            for name in ("window", "left", "right", "num_points", "floor")
        },
        "structure_fingerprint": fingerprint,
        **(info or {}),
        "files": {
            name: {"sha256": _sha256(out / name), "bytes": (out / name).stat().st_size}
            for name in written
        },
    }
    _write_json(out / MANIFEST, manifest)
    _check_round_trip(out, classifier, probe)
    return out


def _check_round_trip(out: Path, classifier: RealizationClassifier, probe: Tensor | None) -> None:
    model = load_model(out)
    if probe is None:
        return
    x = probe.to(torch.float32)
    with torch.no_grad():
        expected = classifier(x)
        scores, _ = model.scores_program(x)
        scripted = torch.jit.load(str(out / SCRIPT))
        agree = (
            torch.equal(model.program(x), expected)
            and torch.equal(scripted(x), expected)
            and np.allclose(scores.numpy(), classifier.scores(x).numpy(), rtol=1e-5, atol=1e-6)
        )
    if not agree:
        raise RuntimeError(f"{out}: the written programs do not answer as the classifier does")
