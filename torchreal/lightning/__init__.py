"""Lightning glue: the data module, the training module and the command-line job."""

from torchreal.lightning.datamodule import ResponseDataModule
from torchreal.lightning.module import RealizationModule

__all__ = ["RealizationModule", "ResponseDataModule"]
