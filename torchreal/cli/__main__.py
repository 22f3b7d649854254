"""``python -m torchreal.cli``: the ``torchreal`` command line."""

import sys

from torchreal.cli import main

sys.exit(main())
