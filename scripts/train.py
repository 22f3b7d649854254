"""The main job, from a checkout: ``python scripts/train.py [--config NAME_OR_PATH] [...]``.

The same as ``torchreal train``: the packaged ``paper`` configuration by default;
``--config quick`` is the same pipeline, smaller; ``--help`` lists every option.
"""

import sys

from torchreal.cli import main

if __name__ == "__main__":
    sys.exit(main(["train", *sys.argv[1:]]))
