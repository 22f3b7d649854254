"""The model directory: the one format a trained model travels in, written and verified here.

:func:`save_model` writes it, :func:`load_model` reads it back and checks every byte and field
against its manifest (:class:`ModelDirectoryError` names the file and field that fails).
"""

from torchreal.model.directory import (
    CALIBRATION,
    FORMAT,
    MANIFEST,
    PARTITION,
    PROGRAM,
    REQUIRED,
    SCORES_PROGRAM,
    SCRIPT,
    STRUCTURE,
    Calibration,
    ModelDirectoryError,
    TrainedModel,
    as_model,
    load_model,
    save_model,
    verify_files,
)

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
