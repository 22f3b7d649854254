"""The LightningCLI of the training job: its own options, and the config file's directory."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from lightning.pytorch.cli import LightningCLI

__all__ = ["TrainCLI"]


def _mjcf_in(path: Path) -> Any:
    try:
        config = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError):
        return None
    structure = (config.get("data") or {}).get("structure") if isinstance(config, dict) else None
    return structure.get("mjcf") if isinstance(structure, dict) else None


class TrainCLI(LightningCLI):
    """LightningCLI with the job's options: ``--output-dir``, ``--ckpt-path``, ``--repeats``.

    A relative ``data.structure.mjcf`` is relative to the config file that names it (the last
    ``--config`` that does), else to the working directory: the CLI passes that file's
    directory to the data module as ``config_dir``.
    """

    def add_arguments_to_parser(self, parser: Any) -> None:  # noqa: D102
        parser.add_argument(
            "--output-dir",
            type=str,
            default="outputs/train",
            help="where the model directory, tables, checkpoint and figures go",
        )
        parser.add_argument(
            "--ckpt-path", type=str, default=None, help="a checkpoint of this job to resume from"
        )
        parser.add_argument(
            "--repeats", type=int, default=10, help="noise draws per test case in the tables"
        )
        parser.link_arguments("output_dir", "trainer.default_root_dir")

    def before_instantiate_classes(self) -> None:
        """Resolve a relative ``data.structure.mjcf`` against its config file's directory."""
        data = self.config.get("data") if hasattr(self.config, "get") else None
        if data is None or data.get("config_dir") is not None:
            return
        structure = data.get("structure")
        mjcf = structure.get("mjcf") if isinstance(structure, dict) else None
        if not isinstance(mjcf, str) or Path(mjcf).is_absolute():
            return
        for config in reversed(self.config.get("config") or []):
            path = Path(getattr(config, "absolute", str(config)))
            if _mjcf_in(path) == mjcf:
                data["config_dir"] = str(path.parent)
                return
