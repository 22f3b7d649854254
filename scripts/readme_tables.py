"""Write the generated result tables of README.md and docs/, or check that they agree.

``python scripts/readme_tables.py`` rewrites every generated block (``<!-- generated: NAME -->``
... ``<!-- end generated -->``) of README.md and the docs pages (:data:`BLOCKS`) from
``results/*.json``;
``--check`` exits with status 1 when a file differs from them. Refresh a results file by
copying a run's ``results.json`` (``outputs/paper/results.json`` after ``torchreal train``)
or a benchmark's ``--json`` output over it.
"""

import argparse
import functools
import json
import sys
from pathlib import Path
from typing import Any

# Run as a script, only scripts/ is on the path; the renderers live in benchmarks/_tables.py,
# beside the benchmarks whose results they render (README tooling, not part of the package).
ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks._tables import (  # noqa: E402
    ROBUSTNESS_HEADLINE,
    accuracy_markdown,
    bayes_check_markdown,
    costs_markdown,
    curves_markdown,
    first_stage_markdown,
    headline_markdown,
    knots_markdown,
    markdown_tables,
    protocols_markdown,
    refine_regulariser_markdown,
    refinement_markdown,
    replace_block,
    reproduction_markdown,
    robustness_aims_markdown,
    robustness_markdown,
    scaling_markdown,
    softening_markdown,
    structures_detail_markdown,
    structures_markdown,
    structures_options_markdown,
    structures_sampling_markdown,
    structures_smooth_markdown,
)

PROTOCOLS = {
    "default": "results/paper.json",
    "other SNRs": "results/paper_other_snrs.json",
    "with Table 2": "results/paper_proportional.json",
}
KNOTS = {
    "current": "results/paper.json",
    "proposed": "results/paper_quantile_knots.json",
    "proposed, at most 16 classes": "results/paper_quantile_knots_16.json",
}


@functools.cache  # several blocks render the same file
def _load(path: str) -> Any:
    return json.loads((ROOT / path).read_text())


# document -> {block name: (results file or files, how to render it)}
BLOCKS = {
    "README.md": {
        "headline": ("results/accuracy.json", headline_markdown),
        "structures": ("results/structures.json", structures_markdown),
        "robustness": (
            "results/robustness.json",
            lambda r: robustness_markdown(r, conditions=ROBUSTNESS_HEADLINE),
        ),
    },
    "docs/reproduction.md": {
        "paper": ("results/paper.json", lambda r: markdown_tables(r, paper=True)),
        "protocols": (
            tuple(PROTOCOLS.values()),
            lambda *runs: protocols_markdown(dict(zip(PROTOCOLS, runs, strict=True))),
        ),
        "reproduction": ("results/reproduction.json", reproduction_markdown),
        "bayes-check": ("results/bayes_check.json", bayes_check_markdown),
        "knots": (
            ("results/knots.json", *KNOTS.values()),
            lambda knots, *runs: knots_markdown(knots, dict(zip(KNOTS, runs, strict=True))),
        ),
    },
    "docs/own-structure.md": {
        "appendage": ("results/appendage.json", lambda r: markdown_tables(r, paper=False)),
        "appendage-waveform": (
            "results/appendage_waveform.json",
            lambda r: markdown_tables(r, paper=False),
        ),
    },
    "docs/benchmarks.md": {
        "accuracy-matched": (
            "results/accuracy.json",
            lambda r: accuracy_markdown(r, matched="torchreal-refine"),
        ),
        "accuracy-all": ("results/accuracy.json", accuracy_markdown),
        "accuracy-costs": ("results/accuracy.json", costs_markdown),
        "curves": ("results/curves.json", curves_markdown),
        "refinement": ("results/refinement.json", refinement_markdown),
        "structures-detail": ("results/structures.json", structures_detail_markdown),
        "structures-sampling": ("results/structures.json", structures_sampling_markdown),
        "structures-smooth": ("results/structures.json", structures_smooth_markdown),
        "bayes-check-appendage": ("results/bayes_check_appendage.json", bayes_check_markdown),
        "first-stage-levers": ("results/first_stage.json", first_stage_markdown),
        "first-stage-levers-smooth": (
            "results/first_stage.json",
            lambda r: first_stage_markdown(r, "smooth"),
        ),
        "refine-regulariser": ("results/refine_regulariser.json", refine_regulariser_markdown),
        "robustness-all": ("results/robustness.json", robustness_markdown),
        "robustness-aims": ("results/robustness.json", robustness_aims_markdown),
        "softening": ("results/softening.json", softening_markdown),
        "structures-options": (
            ("results/structures_16.json", "results/structures_train_snrs.json"),
            lambda default, wider: structures_options_markdown(
                {"SNR inf, 30, 15, 10, 7.5": default, "SNR inf, 300, 100, 30, 15, 10, 7.5": wider}
            ),
        ),
    },
    "docs/scale-out.md": {
        "scaling": ("results/scaling.json", scaling_markdown),
    },
}


def render(document: str, text: str) -> str:
    """``text`` of ``document`` (a key of :data:`BLOCKS`) with its blocks regenerated."""
    for name, (paths, markdown) in BLOCKS[document].items():
        files = (paths,) if isinstance(paths, str) else paths
        text = replace_block(text, name, markdown(*(_load(path) for path in files)))
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 on a change")
    args = parser.parse_args()
    status = 0
    for document in BLOCKS:
        text = (ROOT / document).read_text()
        rendered = render(document, text)
        if args.check:
            if rendered != text:
                print(f"{document} differs from results/*.json: run scripts/readme_tables.py")
                status = 1
        else:
            (ROOT / document).write_text(rendered)
    return status


if __name__ == "__main__":
    sys.exit(main())
