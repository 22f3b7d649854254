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
manifest, every JSON file field by field (each bounded in size and nesting, with no ``NaN`` or
``Infinity``), each program's record length, dtype, outputs and class count against the manifest,
that the two programs are one classifier (the same class on probe records), and that the program
archives hold nothing that would be unpickled. Any mismatch raises :class:`ModelDirectoryError`
(a ``ValueError``) naming the file and the field. A model directory reads nothing outside itself:
it holds no symbolic link, and its MJCF text names no file (no ``<include>``, mesh, texture or
compiler directory). Nothing here depends on the working directory or on a cache, so a directory
copied to another machine loads the same; :func:`save_model` over an existing directory builds
the new one beside it and swaps it in by renames, so an interrupted save leaves the old one whole.

What the manifest protects against, and what it does not: its checksums catch accidental damage
(a truncated copy, a flipped bit, an edited file) and files of different models mixed in one
directory. They do not stop a writer who changes a file and recomputes the checksums: the
manifest vouches for the directory's consistency, not for who wrote it. To use one particular
model and no other, pin it by its digest, the SHA-256 of its ``manifest.json`` (which holds every
other file's SHA-256): :attr:`TrainedModel.digest` gives it (``torchreal realize`` prints it, and
``--json`` has it as ``model_digest``), and ``load_model(path, expect_digest=...)`` or
``torchreal realize ... --expect-digest HEX`` refuses any directory whose digest differs.

The modules: :mod:`~torchreal.model.manifest` (the file names, the format, the manifest and its
check), :mod:`~torchreal.model.calibration`, :mod:`~torchreal.model.archive` (the programs,
exported and checked), :mod:`~torchreal.model.structure` (the MJCF text, checked to name no
file), :mod:`~torchreal.model.save` and :mod:`~torchreal.model.load`.
"""

from torchreal.model.calibration import Calibration
from torchreal.model.load import TrainedModel, as_model, load_model
from torchreal.model.manifest import (
    CALIBRATION,
    FORMAT,
    MANIFEST,
    PARTITION,
    PROGRAM,
    REQUIRED,
    SCORES_PROGRAM,
    SCRIPT,
    STRUCTURE,
    ModelDirectoryError,
    verify_files,
)
from torchreal.model.save import save_model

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
    "Calibration",
    "ModelDirectoryError",
    "TrainedModel",
    "as_model",
    "load_model",
    "save_model",
    "verify_files",
]
