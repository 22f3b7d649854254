"""The main job: design the pattern classes, train the classifier, evaluate it, ship it.

``python scripts/train.py`` runs it on the default station with ``configs/paper.yaml``;
``--config configs/quick.yaml`` is the same pipeline, smaller; ``--help`` lists every option.
"""

from pathlib import Path

from torchreal.lightning.job import main

if __name__ == "__main__":
    main(default_config=Path(__file__).resolve().parents[1] / "configs" / "paper.yaml")
