"""Writing a model directory, then reading it back to check that it answers as the classifier.

:func:`save_model` writes the programs (:mod:`torchreal.model.archive`), the classes, the
calibration and the structure's description, and the manifest last, so a directory interrupted
while being written has no valid manifest and is refused. It then loads the directory with
:func:`~torchreal.model.load_model` and, given probe responses, checks that every written program
answers as the classifier does.
"""

from __future__ import annotations

import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch
from torch import Tensor

from torchreal.model.archive import ScoresAndFeatures, export_program, save_script
from torchreal.model.calibration import Calibration
from torchreal.model.load import load_model
from torchreal.model.manifest import (
    CALIBRATION,
    FORMAT,
    MANIFEST,
    PARTITION,
    PROGRAM,
    SCORES_PROGRAM,
    SCRIPT,
    STRUCTURE,
    sha256,
    write_json,
)
from torchreal.nn import RealizationClassifier
from torchreal.patterns import Partition
from torchreal.sim import StructureDescription

__all__ = ["save_model"]


def _version() -> str:
    """The installed torchreal's version, for the manifest."""
    try:
        return version("torchreal")
    except PackageNotFoundError:  # a checkout on sys.path, not installed
        return "unknown"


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
        export_program(classifier, num_samples, out / PROGRAM)
        export_program(ScoresAndFeatures(classifier), num_samples, out / SCORES_PROGRAM)
    written = [PROGRAM, SCORES_PROGRAM]
    scripts = {SCRIPT: classifier} | {f"model_{n}.pt": c for n, c in (others or {}).items()}
    for name, module in scripts.items():
        save_script(module.cpu().eval(), out / name)
        written.append(name)
    partition.save(out / PARTITION)
    write_json(out / CALIBRATION, calibration.to_dict())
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
            name: {"sha256": sha256(out / name), "bytes": (out / name).stat().st_size}
            for name in written
        },
    }
    write_json(out / MANIFEST, manifest)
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
