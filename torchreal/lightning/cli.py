"""The training job as a LightningCLI: design the classes, train, evaluate, ship."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from lightning.pytorch.cli import LightningCLI

from torchreal.lightning.datamodule import ResponseDataModule
from torchreal.lightning.module import RealizationModule

__all__ = ["TrainCLI", "main"]


class TrainCLI(LightningCLI):
    """LightningCLI with the job's own options: ``--output-dir`` and ``--ckpt-path``."""

    def add_arguments_to_parser(self, parser: Any) -> None:  # noqa: D102
        parser.add_argument(
            "--output-dir",
            type=str,
            default="outputs/train",
            help="where the models, tables, checkpoint and figures go",
        )
        parser.add_argument(
            "--ckpt-path", type=str, default=None, help="a checkpoint of this job to resume from"
        )
        parser.add_argument(
            "--repeats", type=int, default=10, help="noise draws per test case in the tables"
        )
        parser.link_arguments("output_dir", "trainer.default_root_dir")


def main(args: list[str] | None = None, default_config: str | Path | None = None) -> Any:
    """Run the whole job; ``default_config`` is read before the command line.

    Returns the results written to ``results.json`` (None on ranks other than 0).
    """
    from torchreal.report import print_tables, write_report

    parser_kwargs: dict[str, Any] = {}
    if default_config is not None:
        parser_kwargs["default_config_files"] = [str(default_config)]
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
    start = time.perf_counter()
    output = Path(cli.config["output_dir"])
    cli.trainer.fit(cli.model, datamodule=cli.datamodule, ckpt_path=cli.config["ckpt_path"])
    # Everything (optimiser and loop states too), so the job can resume from it.
    cli.trainer.save_checkpoint(output / "checkpoint.ckpt", weights_only=False)
    if not cli.trainer.is_global_zero:
        return None
    results = write_report(
        cli.model,
        cli.datamodule,
        output,
        world_size=cli.trainer.world_size,
        fit_seconds=time.perf_counter() - start,
        repeats=cli.config["repeats"],
    )
    print(print_tables(results))
    print(f"\nwrote {output}/: model.pt, model.pt2, results.json, checkpoint.ckpt, figures")
    return results
