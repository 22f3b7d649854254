"""What every benchmark of the paper model shares: its data module and its JSON output."""

from __future__ import annotations

import json
import os
from typing import Any

from torchreal._io import atomic_write
from torchreal.lightning import ResponseDataModule


def paper_data(cache_dir: str | os.PathLike[str]) -> ResponseDataModule:
    """The ``paper`` configuration's data module, set up from the responses in ``cache_dir``."""
    data = ResponseDataModule(
        samples_per_region=32,
        relative_threshold=0.05,
        num_test=64,
        cache_dir=str(cache_dir),
        progress=False,
    )
    data.setup()
    return data


def write_json(path: str | os.PathLike[str], results: Any, *, indent: int = 1) -> None:
    """``results`` as JSON at ``path``, written atomically."""
    text = json.dumps(results, indent=indent) + "\n"
    atomic_write(path, lambda file: file.write(text.encode()))
