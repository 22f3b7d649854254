"""Write the README's result tables from the committed results, or check that they agree.

``python scripts/readme_tables.py`` rewrites the generated blocks of README.md from
``results/*.json``; ``--check`` exits with status 1 when README.md differs from them. Refresh a
results file by copying a run's ``results.json`` (``outputs/paper/results.json`` after
``python scripts/train.py``) over it.
"""

import argparse
import json
import sys
from pathlib import Path

from torchreal.summary import markdown_tables, replace_block

ROOT = Path(__file__).resolve().parents[1]
# README block name -> (results file, whether the paper's rows belong beside it)
BLOCKS = {"paper": ("results/paper.json", True), "appendage": ("results/appendage.json", False)}


def render(readme: str) -> str:
    for name, (path, paper) in BLOCKS.items():
        results = json.loads((ROOT / path).read_text())
        readme = replace_block(readme, name, markdown_tables(results, paper=paper))
    return readme


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 on a change")
    args = parser.parse_args()
    readme = (ROOT / "README.md").read_text()
    rendered = render(readme)
    if args.check:
        if rendered != readme:
            print("README.md differs from results/*.json: run scripts/readme_tables.py")
            return 1
        return 0
    (ROOT / "README.md").write_text(rendered)
    return 0


if __name__ == "__main__":
    sys.exit(main())
