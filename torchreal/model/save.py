"""Writing a model directory, then reading it back to check that it answers as the classifier.

:func:`save_model` writes the programs (:mod:`torchreal.model.archive`), the classes, the
calibration and the structure's description, and the manifest last, into a new directory beside
the target (same parent, a hidden temporary name). It then loads that directory with
:func:`~torchreal.model.load_model` and, given probe responses, checks that every written program
answers as the classifier does. Only then does it take the target's place, by renames: the old
directory is renamed aside, the new one onto its name, and the old one removed. A save
interrupted or refused at any point before leaves the old directory as it was; the one moment
with no directory at the name is between the two renames.

Saves to one directory take turns: each holds an exclusive lock (``fcntl.flock``) on the
target's parent directory from its first write to its last rename, so two processes or threads
saving at once cannot interleave their renames. Under the lock, a save first recovers what a
crashed one left beside the target: an old directory renamed aside with no target at its name
is renamed back (then replaced as any existing model is), one left aside with the target in
place is removed, and so is a half-written new one.

Files of the target that are not the model's (the training job's ``results.json``,
``checkpoint.ckpt`` and figures) are hard-linked into the new directory, so they survive the swap
and the old directory keeps them until it is gone.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
from collections.abc import Iterator, Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch
from torch import Tensor

from torchreal._io import save_npz
from torchreal.features import WaveformComponents
from torchreal.model.archive import ScoresAndFeatures, export_program, save_script
from torchreal.model.calibration import Calibration
from torchreal.model.load import load_model
from torchreal.model.manifest import (
    CALIBRATION,
    EMULATOR,
    FORMAT,
    MANIFEST,
    PARTITION,
    PROGRAM,
    REQUIRED,
    SCORES_PROGRAM,
    SCRIPT,
    STRUCTURE,
    sha256,
    write_json,
)
from torchreal.nn import PatternRegression, RealizationClassifier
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
    emulator: Mapping[str, np.ndarray] | None = None,
) -> Path:
    """Write a model directory, then load it back and check that it answers as ``classifier``.

    The directory is built and checked beside ``directory``, then renamed into its place (see
    :mod:`torchreal.model.save`), so an interrupted save leaves an existing model whole.

    Args:
        directory: where to write: created, or replaced whole when it exists (its files that
            are not a model's are kept).
        classifier: the fitted classifier; its features must hold the record length.
        partition: the pattern classes it classifies into.
        calibration: its calibration (``dt``, ``num_samples`` as the features').
        structure: the description of the structure it was trained on.
        fingerprint: that structure's :attr:`~torchreal.sim.Structure.fingerprint`.
        others: other variants, written as ``model_<name>.pt`` (TorchScript).
        probe: (N, T) responses on which the written programs must agree with ``classifier``.
        info: extra JSON-ready fields for the manifest (the variant's name, say).
        emulator: the arrays of
            :meth:`~torchreal.evaluation.emulated.EmulatedLikelihood.compress`, written as
            ``emulator.npz``; None: none written.

    Returns:
        Path: ``directory``.

    Raises:
        ValueError: parts that do not agree (record length, classes, dt).
        RuntimeError: the written programs do not answer as ``classifier`` on ``probe``.
    """
    given = Path(directory)
    if given.exists() and not given.is_dir():
        raise ValueError(f"directory: {str(given)!r} exists and is not a directory")
    target = given.resolve()  # a link to a model directory: replace what it points to
    target.parent.mkdir(parents=True, exist_ok=True)
    with _saving_lock(target):
        _recover(target)
        out = _new_directory_beside(target)
        try:
            parts = (partition, calibration, structure, fingerprint, others, info, emulator)
            _write(out, classifier, *parts)
            _check_round_trip(out, classifier, probe)
            if target.is_dir():
                _keep_others(target, out)
            _swap(out, target)
        except BaseException:
            shutil.rmtree(out, ignore_errors=True)
            raise
    return given


@contextlib.contextmanager
def _saving_lock(target: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``target``'s parent directory (no lock where there is no flock).

    The directory itself is locked, not a lock file beside the target: nothing is left behind,
    and there is no lock file to remove while another save waits on it.
    """
    try:
        import fcntl
    except ImportError:  # Windows: no flock; saves there do not take turns
        yield
        return
    fd = os.open(target.parent, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _recover(target: Path) -> None:
    """Put back or remove what an interrupted save left beside ``target`` (under the lock)."""
    pattern = re.compile(rf"\.{re.escape(target.name)}\.[0-9a-f]{{16}}\.(old|new)")
    left = sorted(
        (entry for entry in target.parent.iterdir() if pattern.fullmatch(entry.name)),
        key=lambda entry: entry.stat().st_mtime,
        reverse=True,
    )
    for entry in left:
        if entry.name.endswith(".old") and not target.exists() and entry.is_dir():
            entry.rename(target)  # the last model: the crash came between the two renames
        else:
            shutil.rmtree(entry, ignore_errors=True)


def _new_directory_beside(target: Path) -> Path:
    """A new empty directory in ``target``'s parent, with a hidden random name.

    Made with ``os.mkdir``'s mode 0o777 (narrowed by the umask, as a plain ``mkdir``):
    ``tempfile.mkdtemp`` would make it private (0o700), and the model directory it becomes
    should read like any other.
    """
    for _ in range(100):
        path = target.with_name(f".{target.name}.{secrets.token_hex(8)}.new")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise FileExistsError(f"no free temporary name beside {target} after 100 tries")


def _model_file(name: str) -> bool:
    """Whether a directory entry's name is one a model directory's writer owns."""
    owned = (MANIFEST, *REQUIRED, EMULATOR)
    return name in owned or (name.startswith("model_") and name.endswith(".pt"))


def _keep_others(old: Path, new: Path) -> None:
    """Hard-link ``old``'s entries that are not a model's into ``new`` (folders link by file)."""
    for entry in old.iterdir():
        if _model_file(entry.name) or (new / entry.name).exists():
            continue
        if entry.is_symlink():
            os.symlink(os.readlink(entry), new / entry.name)
        elif entry.is_dir():
            shutil.copytree(entry, new / entry.name, symlinks=True, copy_function=os.link)
        else:
            os.link(entry, new / entry.name)


def _swap(new: Path, target: Path) -> None:
    """Rename ``new`` onto ``target``; an existing ``target`` is renamed aside, then removed."""
    if not target.exists():
        new.rename(target)
        return
    old = target.with_name(f".{target.name}.{secrets.token_hex(8)}.old")
    target.rename(old)
    try:
        new.rename(target)
    except BaseException:
        old.rename(target)  # put the old model back
        raise
    shutil.rmtree(old, ignore_errors=True)


def _write(
    out: Path,
    classifier: RealizationClassifier,
    partition: Partition,
    calibration: Calibration,
    structure: StructureDescription,
    fingerprint: str,
    others: dict[str, RealizationClassifier] | None,
    info: dict[str, Any] | None,
    emulator: Mapping[str, np.ndarray] | None = None,
) -> None:
    """Write the model directory's files into the empty directory ``out``, the manifest last."""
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
    if emulator is not None:
        save_npz(out / EMULATOR, **emulator)
        written.append(EMULATOR)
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
        # The waveform components appended to those features ahead of the projection.
        "waveform_components": _waveform_components(classifier),
        "embedding": _embedding(classifier),
        "structure_fingerprint": fingerprint,
        **(info or {}),
        "files": {
            name: {"sha256": sha256(out / name), "bytes": (out / name).stat().st_size}
            for name in written
        },
    }
    write_json(out / MANIFEST, manifest)


def _waveform_components(classifier: RealizationClassifier) -> int:
    """How many waveform components the classifier appends to its log-power features."""
    waveform = classifier.waveform
    return waveform.num_components if isinstance(waveform, WaveformComponents) else 0


def _embedding(classifier: RealizationClassifier) -> dict[str, Any]:
    """What the Hamming layer's exemplars are points of: the Fisher space, or the knot values."""
    regression = classifier.regression
    if isinstance(regression, PatternRegression):
        return {
            "space": "knot_values",
            "dimensions": regression.out_features,
            "degree": regression.degree,
        }
    return {"space": "fisher", "dimensions": int(classifier.projection.num_components)}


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
