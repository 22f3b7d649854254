"""The training job: design the classes, train, evaluate, ship a model directory.

``torchreal train [--config NAME_OR_PATH] [overrides]`` runs :func:`main` on top of the
packaged ``paper`` configuration (:mod:`torchreal.configs`); :func:`train` is the same job
called from Python. A configuration error (an unknown key, a wrong type or value, a missing
MJCF file) prints ``error: ...`` and exits with status 2 before anything is simulated.
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lightning.fabric.utilities.exceptions import MisconfigurationException

from torchreal._config import integer
from torchreal.configs import TRAINING_CONFIGS, config_path
from torchreal.evaluation import print_tables
from torchreal.lightning import RealizationModule, ResponseDataModule
from torchreal.lightning.cli import TrainCLI
from torchreal.sim import SimulationError
from torchreal.training import VARIANTS
from torchreal.training.report import write_report

__all__ = ["main", "resolve_configs", "train"]


def _builtin_name(value: str) -> str | None:
    """The built-in configuration ``value`` names; None for an existing file.

    A directory of a built-in's name (an earlier ``--output-dir quick``) is no configuration.

    Raises:
        ValueError: ``value`` is neither a file nor a built-in configuration's name.
    """
    if os.path.isfile(value):
        return None
    if value in TRAINING_CONFIGS:
        return value
    path = Path(value)
    # 0.2's spelling, a checkout's configs/NAME.yaml: the files moved into the package.
    if path.parent.name == "configs" and path.suffix == ".yaml" and path.stem in TRAINING_CONFIGS:
        print(
            f"warning: {value} is not a file; using the built-in configuration {path.stem!r} "
            f"(give --config {path.stem})",
            file=sys.stderr,
        )
        return path.stem
    raise ValueError(
        f"--config {value}: no such file, and not a built-in configuration "
        f"({', '.join(TRAINING_CONFIGS)})"
    )


def resolve_configs(args: Sequence[str]) -> list[str]:
    """``args`` with every ``--config NAME`` of a built-in configuration made its packaged path.

    A value that is an existing file stays the user's file, whatever its name.
    """
    resolved = list(args)
    for i, arg in enumerate(resolved):
        if arg == "--config" and i + 1 < len(resolved):
            name = _builtin_name(resolved[i + 1])
            if name is not None:
                resolved[i + 1] = str(config_path(name))
        elif arg.startswith("--config="):
            name = _builtin_name(arg.split("=", 1)[1])
            if name is not None:
                resolved[i] = f"--config={config_path(name)}"
    return resolved


def train(
    config: str | os.PathLike[str] = "paper",
    *,
    output_dir: str | os.PathLike[str] | None = None,
    overrides: Mapping[str, Any] | Sequence[str] = (),
) -> dict[str, Any]:
    """Run the training job from Python, as ``torchreal train`` does.

    Args:
        config: a built-in configuration (``paper``, ``quick``, ``appendage``,
            ``quantile_knots``) or the path of a YAML file, read on top of ``paper``.
        output_dir: where the model directory goes (default the configuration's own).
        overrides: options as the command line spells them, either a mapping
            (``{"trainer.max_epochs": 2, "data.structure": {"appendage": {}}}``) or a list of
            arguments (``["--trainer.max_epochs", "2"]``).

    Returns:
        The results written to ``results.json`` beside the model directory.

    Raises:
        SystemExit: status 2 on a configuration error (after printing ``error: ...``).
    """
    args = ["--config", os.fspath(config)]
    if output_dir is not None:
        args += ["--output-dir", os.fspath(output_dir)]
    if isinstance(overrides, Mapping):
        for key, value in overrides.items():
            text = value if isinstance(value, str) else json.dumps(value)
            args.append(f"--{key}={text}")
    else:
        args += list(overrides)
    results = main(args)
    if results is None:  # a rank other than 0 under data parallelism
        return {}
    return dict(results)


def main(args: list[str] | None = None, default_config: str | Path | None = None) -> Any:
    """Run the whole job; ``default_config`` is read before the command line.

    Args:
        args: the command line after ``train`` (default ``sys.argv[1:]``); ``--config`` takes
            a built-in configuration's name or a file's path.
        default_config: read before ``args``; default the packaged ``paper`` configuration.

    Returns:
        The results written to ``results.json`` (None on ranks other than 0).

    Raises:
        SystemExit: status 2 on a configuration error (after printing ``error: ...``).
    """
    if default_config is None:
        default_config = str(config_path("paper"))
    parser_kwargs: dict[str, Any] = {
        "default_config_files": [str(default_config)],
        "prog": "torchreal train",
    }
    try:
        args = resolve_configs(sys.argv[1:] if args is None else args)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    try:
        with warnings.catch_warnings():
            # The job is always given its arguments: those after ``torchreal train``.
            warnings.filterwarnings("ignore", "LightningCLI's args parameter")
            cli = TrainCLI(
                RealizationModule,
                ResponseDataModule,
                seed_everything_default=0,
                run=False,
                args=args,
                parser_kwargs=parser_kwargs,
                save_config_kwargs={"overwrite": True},
                trainer_defaults={
                    "max_epochs": 20,
                    "num_sanity_val_steps": 0,
                    "log_every_n_steps": 1,
                    "enable_checkpointing": False,
                },
            )
    except (ValueError, TypeError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    except MisconfigurationException as error:  # Lightning's refusal of a trainer.* value
        print(f"error: trainer: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    try:
        repeats = integer("repeats", cli.config["repeats"])
    except (ValueError, TypeError) as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    try:
        return _run(cli, repeats)
    except (ValueError, TypeError, OSError, MemoryError, SimulationError) as error:
        # A structure that misbehaves once simulated (it diverges, its responses are all alike,
        # a file cannot be written): the user's input, said in one line, not a traceback.
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None


def _run(cli: TrainCLI, repeats: int) -> Any:
    """Fit, save the checkpoint, write the model directory and its report."""
    start = time.perf_counter()
    output = Path(cli.config["output_dir"])
    module, data = cli.model, cli.datamodule
    resume = cli.config["ckpt_path"]
    try:
        # weights_only: the restricted unpickler, whatever torch's default or its environment
        # says; the job's own checkpoints hold only tensors and plain containers.
        cli.trainer.fit(module, datamodule=data, ckpt_path=resume, weights_only=True)
    except pickle.UnpicklingError:
        raise ValueError(
            f"--ckpt-path {resume} holds objects other than tensors and plain containers: "
            "not a checkpoint of this job, and unpickling it could run code, so it is not loaded"
        ) from None
    # Everything (optimiser and loop states too), so the job can resume from it.
    cli.trainer.save_checkpoint(output / "checkpoint.ckpt", weights_only=False)
    if not cli.trainer.is_global_zero:
        return None
    assert data.dichotomy is not None  # set up by fit
    results = write_report(
        output,
        classifiers={variant: module.classifier(variant) for variant in VARIANTS},
        recommended=module.settings.recommended,
        reference_rms=module.reference_rms,
        datasets=data.datasets,
        dichotomy=data.dichotomy,
        structure=data.structure,
        description=data.description,
        world_size=cli.trainer.world_size,
        fit_seconds=time.perf_counter() - start,
        repeats=repeats,
        training_noise=module.settings.protocol(),
    )
    print(print_tables(results))
    print(f"\nwrote {output}/: the model directory (model.pt2, model.pt, manifest.json, ...),")
    print("results.json, checkpoint.ckpt and the figures")
    return results
