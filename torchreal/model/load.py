"""Reading a model directory back: every file and field checked before the model is handed out.

:func:`load_model` verifies the files against the manifest
(:func:`~torchreal.model.manifest.verify_files`), reads the classes, the calibration and the
structure's description, checks that they and each program agree with the manifest (record
length, dtype, classes, knots, dt), and loads the programs only from archives that hold nothing
to unpickle (:func:`~torchreal.model.archive.check_archive`).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import torch
from torch import Tensor, nn

from torchreal.model.archive import input_spec, load_program
from torchreal.model.calibration import Calibration
from torchreal.model.manifest import (
    CALIBRATION,
    PARTITION,
    PROGRAM,
    SCORES_PROGRAM,
    STRUCTURE,
    ModelDirectoryError,
    agree,
    verify_files,
)
from torchreal.patterns import Partition
from torchreal.sim import Structure, StructureDescription

__all__ = ["TrainedModel", "as_model", "load_model"]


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


def as_model(model: str | os.PathLike[str] | TrainedModel) -> TrainedModel:
    """``model`` itself when already loaded, else :func:`load_model` of that directory."""
    return model if isinstance(model, TrainedModel) else load_model(model)


def load_model(model_dir: str | os.PathLike[str]) -> TrainedModel:
    """Load a model directory, verifying everything (see :mod:`torchreal.model`).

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
    agree(CALIBRATION, "dt", calibration.dt, manifest["dt"])
    agree(CALIBRATION, "num_samples", calibration.num_samples, manifest["num_samples"])
    agree(CALIBRATION, "num_classes", calibration.num_classes, manifest["num_classes"])
    agree(PARTITION, "num_classes", partition.num_classes, manifest["num_classes"])
    agree(PARTITION, "number of knots", partition.space.dim, manifest["num_knots"])
    if "knots" in structure.options:
        agree(
            STRUCTURE, "options.knots", structure.options["knots"], partition.space.knots.tolist()
        )
    for name in ("dt", "duration"):
        if name in structure.options:
            value = float(structure.options[name])
            expected = manifest["dt"] if name == "dt" else manifest["dt"] * manifest["num_samples"]
            agree(STRUCTURE, f"options.{name}", value, expected)
    programs = {}
    for name in (PROGRAM, SCORES_PROGRAM):
        program = load_program(directory / name)
        length, dtype = input_spec(program)
        agree(name, "input length", length, manifest["num_samples"])
        agree(name, "input dtype", str(dtype), manifest.get("dtype", "torch.float32"))
        labels = program.state_dict.get("similarity.exemplar_labels")
        if labels is None:
            labels = program.state_dict.get("classifier.similarity.exemplar_labels")
        if labels is None:
            raise ModelDirectoryError(f"{name}: no exemplar labels among its weights")
        agree(name, "number of classes", int(labels.max()) + 1, manifest["num_classes"])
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
