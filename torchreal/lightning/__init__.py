"""Lightning glue: the data module, the training module and the job (``torchreal train``)."""

from torchreal.lightning.datamodule import ResponseDataModule
from torchreal.lightning.module import RealizationModule

from torchreal.lightning.job import train  # isort: skip  (the job imports the two above)

__all__ = ["RealizationModule", "ResponseDataModule", "train"]
