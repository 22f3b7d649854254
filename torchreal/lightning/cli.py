"""The LightningCLI of the training job: its own options, and the config file's directory."""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from lightning.pytorch.cli import LightningCLI

from torchreal._config import integer, number

__all__ = ["TrainCLI"]

# Trainer counts and the least each may be (None: Lightning's default, always allowed). -1,
# Lightning's "no limit" for max_epochs, is refused: the job trains a fixed number of epochs.
_TRAINER_COUNTS = {
    "max_epochs": 1,
    "min_epochs": 0,
    "min_steps": 0,
    "log_every_n_steps": 1,
    "check_val_every_n_epoch": 1,
    "accumulate_grad_batches": 1,
    "num_nodes": 1,
    "num_sanity_val_steps": -1,
}
_TRAINER_NUMBERS = (
    "gradient_clip_val",
    "limit_train_batches",
    "limit_val_batches",
    "limit_test_batches",
    "limit_predict_batches",
)


def check_trainer_options(trainer: Any) -> None:
    """Refuse ``trainer.*`` values Lightning would take badly: an endless run, or a traceback.

    Raises:
        TypeError: a count that is not an integer, a number that is not a number.
        ValueError: a value out of range; the message names the option.
    """
    for name, minimum in _TRAINER_COUNTS.items():
        value = trainer.get(name)
        if value is not None:
            integer(f"trainer.{name}", value, minimum=minimum)
    max_steps = trainer.get("max_steps")
    if max_steps is not None and max_steps != -1:
        integer("trainer.max_steps", max_steps)
    for name in _TRAINER_NUMBERS:
        value = trainer.get(name)
        if value is not None and number(f"trainer.{name}", value, positive=False) < 0:
            raise ValueError(f"trainer.{name} must be at least 0, received {value!r}")
    devices = trainer.get("devices")
    count = devices
    if isinstance(devices, str) and devices.strip().lstrip("-").isdigit():
        count = int(devices)
    if not isinstance(count, bool) and isinstance(count, int) and count != -1 and count < 1:
        raise ValueError(
            f"trainer.devices must be at least 1 (or -1 for all, or 'auto'), received {devices!r}"
        )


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
        # The springs' scales of model.augment are simulated: the data module builds them.
        parser.link_arguments("model.augment", "data.augment")

    def parse_arguments(self, parser: Any, args: Any) -> None:  # noqa: D102
        self._arguments = [str(a) for a in args] if isinstance(args, list | tuple) else None
        if self._arguments is None and args is None:
            self._arguments = sys.argv[1:]
        super().parse_arguments(parser, args)

    def _from_command_line(self, keys: tuple[str, ...]) -> bool:
        """Whether the command line sets ``keys`` after the last ``--config`` (so it wins)."""
        arguments = getattr(self, "_arguments", None) or []
        dotted = ".".join(keys)
        flags = {f"--{dotted}", f"--{dotted.replace('_', '-')}"}
        last_config, last_flag = -1, -1
        for n, argument in enumerate(arguments):
            name = argument.split("=", 1)[0]
            if name == "--config":
                last_config = n
            elif name in flags:
                last_flag = n
        return last_flag > last_config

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
        """Check the ``trainer.*`` values; resolve the user's relative paths against their files.

        ``output_dir``, ``data.cache_dir`` and ``data.structure.mjcf`` written in a user's config
        file are relative to that file's directory.
        """
        if not hasattr(self.config, "get"):
            return
        trainer = self.config.get("trainer")
        if trainer is not None:
            check_trainer_options(trainer)
        configs = self._user_configs()
        for keys in _PATHS:
            owner: Any = self.config
            for key in keys[:-1]:
                owner = owner.get(key) if hasattr(owner, "get") else None
            value = owner.get(keys[-1]) if hasattr(owner, "get") else None
            if not isinstance(value, str) or Path(value).expanduser().is_absolute():
                continue
            if self._from_command_line(keys):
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
