"""What every benchmark of a trained model shares: its model directory, its data, its JSON output.

A benchmark that measures a trained model takes ``--model DIR`` (default ``outputs/paper``, the
paper job's output) and reads the data the model was trained on from the job's ``config.yaml``
there (the paper config's data when the directory has none). A missing directory, or one that
is not a model directory, ends the benchmark with ``error: ...`` and exit status 2, naming the
command that writes one.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any, NoReturn

import yaml

from torchreal._io import atomic_write
from torchreal.lightning import ResponseDataModule
from torchreal.model import ModelDirectoryError, TrainedModel, load_model

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MODEL = ROOT / "outputs" / "paper"
DEFAULT_CACHE = ROOT / "outputs" / "cache"
# The data of the paper configuration, for a model directory without the job's config.yaml.
PAPER_DATA = {"samples_per_region": 32, "relative_threshold": 0.05, "num_test": 64}


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """``--model DIR`` and ``--cache-dir DIR``, with the paper job's defaults."""
    parser.add_argument(
        "--model",
        type=Path,
        default=DEFAULT_MODEL,
        help="the trained model directory (default outputs/paper: torchreal train)",
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=DEFAULT_CACHE,
        help="the response cache the model's classes and test sets are read from",
    )


def _fail(message: str) -> NoReturn:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def model_or_exit(directory: str | os.PathLike[str]) -> TrainedModel:
    """The model directory at ``directory``, or ``error: ...`` on stderr and exit status 2."""
    path = Path(directory)
    try:
        return load_model(path)
    except (FileNotFoundError, ModelDirectoryError) as error:
        why = "" if not path.exists() else f" ({error})"
        _fail(
            f"no model directory at {path}{why}; train one with torchreal train --output-dir {path}"
        )


def model_data(
    model: TrainedModel, directory: str | os.PathLike[str], cache_dir: str | os.PathLike[str]
) -> ResponseDataModule:
    """The data module ``model`` was trained on, set up from the response cache.

    Its options are the ``data`` section of the job's ``config.yaml`` beside the model (the
    paper config's when there is none), the cache ``cache_dir``. A model whose classes are not
    that data's ends the benchmark with ``error: ...`` and exit status 2.
    """
    config = Path(directory) / "config.yaml"
    if config.is_file():
        options = dict((yaml.safe_load(config.read_text()) or {}).get("data") or {})
        source = str(config)
    else:
        options, source = dict(PAPER_DATA), "the paper configuration (no config.yaml beside it)"
    options.update(cache_dir=str(cache_dir), progress=False, scheduler=None)
    data = ResponseDataModule(**options)
    data.setup()
    assert data.partition is not None  # set up above
    if _tree(model.partition) != _tree(data.partition):
        _fail(
            f"the classes of the model at {directory} are not those of its data ({source}); "
            "retrain it, or pass the --model directory the data belongs to"
        )
    return data


def _tree(partition: Any) -> dict[str, Any]:
    return {k: v for k, v in partition.to_dict().items() if k != "info"}


def paper_data(cache_dir: str | os.PathLike[str]) -> ResponseDataModule:
    """The ``paper`` configuration's data module, set up from the responses in ``cache_dir``."""
    data = ResponseDataModule(**PAPER_DATA, cache_dir=str(cache_dir), progress=False)
    data.setup()
    return data


def write_json(path: str | os.PathLike[str], results: Any, *, indent: int = 1) -> None:
    """``results`` as JSON at ``path``, written atomically."""
    text = json.dumps(results, indent=indent) + "\n"
    atomic_write(path, lambda file: file.write(text.encode()))
