"""The training job: design the classes, train, evaluate, ship a model directory.

``python scripts/train.py`` runs :func:`main` with ``configs/paper.yaml``. A configuration
error (an unknown key, a wrong type or value, a missing MJCF file) prints ``error: ...`` and
exits with status 2 before anything is simulated.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

from torchreal.evaluation import print_tables
from torchreal.lightning import RealizationModule, ResponseDataModule
from torchreal.lightning.cli import TrainCLI
from torchreal.training import DEFAULT_TRAIN_SNRS, VARIANTS
from torchreal.training.report import write_report

__all__ = ["main"]


def _training_noise(module: RealizationModule) -> dict[str, Any]:
    """What the noise-aware variant was trained on, for ``results.json``: the protocol."""
    settings = module.settings
    snrs = DEFAULT_TRAIN_SNRS if settings.train_snrs is None else settings.train_snrs
    return {
        "snrs": ["inf" if math.isinf(s) else s for s in snrs],
        "levels": list(settings.train_levels),
        "floor": settings.train_floor if settings.train_levels else None,
    }


def main(args: list[str] | None = None, default_config: str | Path | None = None) -> Any:
    """Run the whole job; ``default_config`` is read before the command line.

    Returns:
        The results written to ``results.json`` (None on ranks other than 0).

    Raises:
        SystemExit: status 2 on a configuration error (after printing ``error: ...``).
    """
    parser_kwargs: dict[str, Any] = {}
    if default_config is not None:
        parser_kwargs["default_config_files"] = [str(default_config)]
    try:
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
    start = time.perf_counter()
    output = Path(cli.config["output_dir"])
    module, data = cli.model, cli.datamodule
    cli.trainer.fit(module, datamodule=data, ckpt_path=cli.config["ckpt_path"])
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
        repeats=cli.config["repeats"],
        training_noise=_training_noise(module),
    )
    print(print_tables(results))
    print(f"\nwrote {output}/: the model directory (model.pt2, model.pt, manifest.json, ...),")
    print("results.json, checkpoint.ckpt and the figures")
    return results
