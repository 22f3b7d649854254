"""The LightningCLI of the training job: its own options, and the config file's directory."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from lightning.pytorch.cli import LightningCLI

__all__ = ["TrainCLI"]


_PACKAGED = Path(str(resources.files("torchreal.configs")))
_PATHS = (("output_dir",), ("data", "cache_dir"))
"""The job's path options that a config file's directory anchors (``data.structure.mjcf`` is
passed on as ``data.config_dir``)."""


def _read(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError):
        return None


def _lookup(config: Any, keys: tuple[str, ...]) -> Any:
    for key in keys:
        if not isinstance(config, dict):
            return None
        config = config.get(key)
    return config


def _mjcf_in(path: Path) -> Any:
    structure = _lookup(_read(path), ("data", "structure"))
    return structure.get("mjcf") if isinstance(structure, dict) else None


class TrainCLI(LightningCLI):
    """LightningCLI with the job's options: ``--output-dir``, ``--ckpt-path``, ``--repeats``.

    A relative path written in a config file of the user's (``output_dir``,
    ``data.cache_dir``, ``data.structure.mjcf``) is relative to that file's directory: the
    last ``--config`` file that gives the value the job ends with anchors it. A path from the
    command line (``--output-dir``, ``--data.cache_dir ...``), from a packaged configuration
    or from a default stays relative to the working directory (a packaged configuration lives
    inside the installed package, no place to write). The MJCF's directory goes to the data
    module as ``config_dir``.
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

    def _user_configs(self) -> list[tuple[Path, Any]]:
        """The ``--config`` files of the user's, last first, with their contents."""
        files = []
        for config in reversed(self.config.get("config") or []):
            path = Path(getattr(config, "absolute", str(config))).resolve()
            if path.parent == _PACKAGED.resolve():
                continue
            files.append((path, _read(path)))
        return files

    def before_instantiate_classes(self) -> None:
        """Make the relative paths of the user's config files relative to those files."""
        if not hasattr(self.config, "get"):
            return
        configs = self._user_configs()
        for keys in _PATHS:
            owner: Any = self.config
            for key in keys[:-1]:
                owner = owner.get(key) if hasattr(owner, "get") else None
            value = owner.get(keys[-1]) if hasattr(owner, "get") else None
            if not isinstance(value, str) or Path(value).expanduser().is_absolute():
                continue
            for path, contents in configs:
                if _lookup(contents, keys) == value:
                    owner[keys[-1]] = str(path.parent / value)
                    break
        trainer = self.config.get("trainer")
        if trainer is not None and trainer.get("default_root_dir") is not None:
            trainer["default_root_dir"] = self.config["output_dir"]  # linked to output_dir
        data = self.config.get("data")
        if data is None or data.get("config_dir") is not None:
            return
        structure = data.get("structure")
        mjcf = structure.get("mjcf") if isinstance(structure, dict) else None
        if not isinstance(mjcf, str) or Path(mjcf).is_absolute():
            return
        for path, _ in configs:
            if _mjcf_in(path) == mjcf:
                data["config_dir"] = str(path.parent)
                return
