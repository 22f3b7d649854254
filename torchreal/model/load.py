"""Reading a model directory back: every file and field checked before the model is handed out.

:func:`load_model` reads each file once and verifies those bytes against the manifest
(:func:`~torchreal.model.manifest.verified_contents`), and against a pinned digest when given one;
everything after is parsed from the same bytes, never from the file again. It reads the
classes, the calibration and the structure's description (its MJCF naming no file:
:mod:`torchreal.model.structure`), checks that they and each program agree with the manifest
(record length, dtype, classes, knots, dt), and loads the programs only from archives that hold
nothing to unpickle (:func:`~torchreal.model.archive.check_archive`). The two programs must be
one classifier: the same exemplars and labels, and on probe records made from the calibration
(:func:`probe_records`) the class of ``model.pt2`` is the best-scoring class of
``model_scores.pt2``.
"""

from __future__ import annotations

import io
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

from torchreal._config import number
from torchreal.model.archive import input_spec, load_program, output_count
from torchreal.model.calibration import Calibration
from torchreal.model.manifest import (
    CALIBRATION,
    EMULATOR,
    EMULATOR_ARRAYS,
    PARTITION,
    PROGRAM,
    SCORES_PROGRAM,
    STRUCTURE,
    ModelDirectoryError,
    agree,
    emulator_mismatch,
    parse_json,
    verified_contents,
)
from torchreal.model.structure import parse_structure
from torchreal.patterns import Partition
from torchreal.sim import Structure, StructureDescription

__all__ = ["TrainedModel", "as_model", "load_model", "probe_records"]

_DIGEST = re.compile(r"[0-9a-f]{64}")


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
        digest: the SHA-256 of its ``manifest.json`` in hex, which pins every file (the
            manifest holds their SHA-256): ``load_model(path, expect_digest=digest)`` loads this
            model and no other.
        emulator: ``emulator.npz``'s arrays (``patterns`` ``(N, K)``, ``mean`` ``(T,)``,
            ``basis`` ``(r, T)``, ``components`` ``(N, r)``), from which
            :class:`~torchreal.evaluation.emulated.EmulatedLikelihood` is built; None where the
            directory has none (written before it, or saved without one).
    """

    program: nn.Module
    scores_program: nn.Module
    exemplars: Tensor
    partition: Partition
    calibration: Calibration
    structure: StructureDescription
    manifest: dict[str, Any] = field(repr=False)
    directory: Path
    digest: str = ""
    emulator: dict[str, np.ndarray] | None = field(default=None, repr=False, compare=False)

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


def load_model(
    model_dir: str | os.PathLike[str], *, expect_digest: str | None = None
) -> TrainedModel:
    """Load a model directory, verifying everything (see :mod:`torchreal.model`).

    Args:
        model_dir: a directory written by :func:`save_model` (the training job's output).
        expect_digest: the model's :attr:`TrainedModel.digest` (64 hex digits) when the model
            is pinned: a directory whose manifest has another digest is refused.

    Returns:
        TrainedModel: the programs, the classes, the calibration and the structure.

    Raises:
        FileNotFoundError: no directory or no manifest.
        ValueError: ``expect_digest`` is not 64 hex digits.
        ModelDirectoryError: any file missing, altered or inconsistent, naming file and field;
            a digest other than ``expect_digest``.
    """
    if expect_digest is not None:
        if not isinstance(expect_digest, str) or not _DIGEST.fullmatch(expect_digest.lower()):
            raise ValueError(
                f"expect_digest must be a SHA-256 in hex (64 digits), received {expect_digest!r}"
            )
        expect_digest = expect_digest.lower()
    directory = Path(model_dir)
    manifest, digest, contents = verified_contents(directory)
    if expect_digest is not None and digest != expect_digest:
        raise ModelDirectoryError(
            f"manifest.json: its SHA-256 is {digest}, not the expected {expect_digest} "
            "(another model, or this one altered)"
        )
    try:
        parse_json(contents[PARTITION], PARTITION)  # bounded, no NaN
        partition = Partition.from_json(contents[PARTITION].decode("utf-8"), source=PARTITION)
    except ValueError as error:
        raise ModelDirectoryError(str(error)) from None
    try:
        calibration = Calibration.from_dict(parse_json(contents[CALIBRATION], CALIBRATION))
    except ModelDirectoryError:
        raise
    except ValueError as error:
        raise ModelDirectoryError(f"{CALIBRATION}: {error}") from None
    structure = parse_structure(contents[STRUCTURE], where=STRUCTURE)
    agree(CALIBRATION, "dt", calibration.dt, manifest["dt"])
    agree(CALIBRATION, "num_samples", calibration.num_samples, manifest["num_samples"])
    agree(CALIBRATION, "num_classes", calibration.num_classes, manifest["num_classes"])
    agree(PARTITION, "num_classes", partition.num_classes, manifest["num_classes"])
    agree(PARTITION, "number of knots", partition.space.dim, manifest["num_knots"])
    if "knots" in structure.options:
        agree(
            STRUCTURE, "options.knots", structure.options["knots"], partition.space.knots.tolist()
        )
    curves = structure.options.get("unknown")
    if isinstance(curves, list):  # several curves: their knots end to end, in the same sizes
        if not all(isinstance(c, dict) and isinstance(c.get("knots"), list) for c in curves):
            raise ModelDirectoryError(f"{STRUCTURE}: field options.unknown lists no knots")
        knots = [x for curve in curves for x in curve["knots"]]
        agree(STRUCTURE, "options.unknown's knots", knots, partition.space.knots.tolist())
        sizes = [len(curve["knots"]) for curve in curves]
        agree(STRUCTURE, "options.unknown's sizes", sizes, list(partition.space.sizes))
    for name in ("dt", "duration"):
        if name in structure.options:
            try:
                value = number(f"field options.{name}", structure.options[name])
            except (TypeError, ValueError) as error:
                raise ModelDirectoryError(f"{STRUCTURE}: {error}") from None
            expected = manifest["dt"] if name == "dt" else manifest["dt"] * manifest["num_samples"]
            agree(STRUCTURE, f"options.{name}", value, expected)
    programs = {}
    weights: dict[str, tuple[Tensor, Tensor]] = {}
    for name, prefix, outputs in ((PROGRAM, "", 1), (SCORES_PROGRAM, "classifier.", 2)):
        program = load_program(directory / name, data=contents[name])
        if output_count(program) != outputs:
            raise ModelDirectoryError(
                f"{name}: a program of {output_count(program)} outputs, expected {outputs} "
                f"({'classes' if outputs == 1 else 'class scores and projected features'}); "
                "the programs are swapped or from elsewhere"
            )
        length, dtype = input_spec(program)
        agree(name, "input length", length, manifest["num_samples"])
        agree(name, "input dtype", str(dtype), manifest.get("dtype", "torch.float32"))
        exemplars = program.state_dict.get(f"{prefix}similarity.exemplars")
        labels = program.state_dict.get(f"{prefix}similarity.exemplar_labels")
        if exemplars is None or labels is None:
            raise ModelDirectoryError(f"{name}: no exemplars and labels among its weights")
        agree(name, "number of classes", int(labels.max()) + 1, manifest["num_classes"])
        programs[name] = program
        weights[name] = (exemplars.detach(), labels.detach())
    model = TrainedModel(
        program=programs[PROGRAM].module(),
        scores_program=programs[SCORES_PROGRAM].module(),
        exemplars=weights[PROGRAM][0],
        partition=partition,
        calibration=calibration,
        structure=structure,
        manifest=manifest,
        directory=directory,
        digest=digest,
        emulator=_emulator(contents[EMULATOR], manifest) if EMULATOR in contents else None,
    )
    _check_one_classifier(model, weights)
    return model


def _emulator(data: bytes, manifest: dict[str, Any]) -> dict[str, np.ndarray]:
    """``emulator.npz``'s arrays from its verified bytes, checked.

    No pickled object; the four arrays of finite float64, in shapes that agree with one another
    and with the manifest (:func:`~torchreal.model.manifest.emulator_mismatch`).
    """
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as file:
            arrays = {name: file[name] for name in file.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise ModelDirectoryError(f"{EMULATOR}: not a readable .npz of arrays ({error})") from None
    if sorted(arrays) != sorted(EMULATOR_ARRAYS):
        raise ModelDirectoryError(
            f"{EMULATOR}: holds {sorted(arrays)}, expected {sorted(EMULATOR_ARRAYS)}"
        )
    for name in EMULATOR_ARRAYS:
        if arrays[name].dtype != np.float64 or not np.isfinite(arrays[name]).all():
            raise ModelDirectoryError(f"{EMULATOR}: {name} must be finite float64")
    mismatch = emulator_mismatch(arrays, manifest["num_knots"], manifest["num_samples"])
    if mismatch is not None:
        name, shape, expected = mismatch
        raise ModelDirectoryError(
            f"{EMULATOR}: {name} has shape {shape}, expected {expected} "
            "(patterns (N, knots), mean (T,), basis (r, T), components (N, r))"
        )
    return arrays


def probe_records(calibration: Calibration, count: int = 8) -> Tensor:
    """Deterministic records ``(count, T)`` float32 at the calibration's scale, for checks.

    Gaussian samples from a fixed seed, scaled to the geometric mean of the calibration's rms
    range (1 where it is unbounded).
    """
    low, high = calibration.rms_min, calibration.rms_max
    scale = math.sqrt(low * high) if low > 0 and math.isfinite(high) else 1.0
    generator = torch.Generator().manual_seed(0)
    return scale * torch.randn(count, calibration.num_samples, generator=generator)


def _check_one_classifier(model: TrainedModel, weights: dict[str, tuple[Tensor, Tensor]]) -> None:
    """Refuse two programs that are not one classifier (see :mod:`torchreal.model.load`)."""
    (exemplars, labels), (other_exemplars, other_labels) = weights[PROGRAM], weights[SCORES_PROGRAM]
    if not (torch.equal(exemplars, other_exemplars) and torch.equal(labels, other_labels)):
        raise ModelDirectoryError(
            f"{PROGRAM}, {SCORES_PROGRAM}: different exemplars or labels; not one classifier"
        )
    x = probe_records(model.calibration).to(model.dtype)
    try:
        with torch.no_grad():
            classes = model.program(x)
            scores, _ = model.scores_program(x)
    except Exception as error:  # noqa: BLE001 - a program that cannot run its record is refused
        raise ModelDirectoryError(
            f"{PROGRAM}, {SCORES_PROGRAM}: the programs fail on a probe record ({error})"
        ) from None
    answered = classes >= 0  # -1: the maxnet did not converge on that row
    best = scores.max(dim=-1).values
    chosen = scores.gather(-1, classes.clamp_min(0).unsqueeze(-1)).squeeze(-1)
    if not bool(torch.all(~answered | torch.isclose(chosen, best, rtol=1e-5, atol=1e-6))):
        raise ModelDirectoryError(
            f"{PROGRAM}, {SCORES_PROGRAM}: on probe records the class of {PROGRAM} is not the "
            f"best-scoring class of {SCORES_PROGRAM}; not one classifier"
        )
