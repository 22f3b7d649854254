"""The README's result tables, rendered from a training job's ``results.json``.

The README shows numbers; these functions make them, so that a table can be regenerated from
the committed results (``scripts/readme_tables.py``) and a test can check that the README
still agrees with them.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from torchreal.evaluation import PAPER_TABLE1, PAPER_TABLE2, PROPORTIONAL_FLOORS

__all__ = ["markdown_tables", "replace_block"]

_ROWS = (
    ("uniform", "noise_aware"),
    ("centre", "noise_aware"),
    ("smooth", "noise_aware"),
    ("training", "noise_aware"),
    ("uniform", "faithful"),
    ("centre", "faithful"),
)


def _percent(rows: list[dict[str, Any]]) -> list[str]:
    return [f"{100 * row['accuracy']:.1f}" for row in rows]


def _line(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def markdown_tables(results: Mapping[str, Any], *, paper: bool = True) -> str:
    """Tables 1 and 2 of a run as Markdown, percent correct, one row per test set and variant.

    Args:
        results: a ``results.json`` of the training job.
        paper: add the paper's rows (for the station; another structure has no paper row).
    """
    snrs = [row["snr"] for row in results[results["variant"]]["uniform"]["fixed_noise"]]
    table1 = [
        _line(
            ["test set, variant", *(f"SNR {s if isinstance(s, str) else f'{s:g}'}" for s in snrs)]
        )
    ]
    table1.append(_line(["---"] * (len(snrs) + 1)))
    if paper:
        table1.append(
            _line(
                ["paper, Table 1 (64 random cases)", *(f"{v:.2f}" for v in PAPER_TABLE1.values())]
            )
        )
    for name, variant in _ROWS:
        if variant in results and name in results[variant]:
            rows = results[variant][name]["fixed_noise"]
            table1.append(_line([f"{name}, {variant}", *_percent(rows)]))
    for name, rows in results["bayes_limit"].items():
        table1.append(_line([f"Bayes estimate, {name}", *_percent(rows)]))
    proportional = results[results["variant"]]["uniform"]["proportional_noise"]
    header = [
        f"{100 * r['level']:.0f} %" + (f", MNL {r['floor']:.0e}" if i % 4 == 0 else "")
        for i, r in enumerate(proportional)
    ]
    table2 = [_line(["test set, variant", *header]), _line(["---"] * (len(header) + 1))]
    if paper:
        values = [
            f"{PAPER_TABLE2[f][lvl]:.2f}" for f in PROPORTIONAL_FLOORS for lvl in PAPER_TABLE2[f]
        ]
        table2.append(_line(["paper, Table 2", *values]))
    for name, variant in _ROWS[:3] + _ROWS[4:5]:
        if variant in results and name in results[variant]:
            rows = results[variant][name]["proportional_noise"]
            table2.append(_line([f"{name}, {variant}", *_percent(rows)]))
    return "\n".join(table1) + "\n\n" + "\n".join(table2)


def replace_block(text: str, name: str, content: str) -> str:
    """``text`` with the block named ``name`` replaced by ``content``.

    A block runs from a line ``<!-- generated: name -->`` to ``<!-- end generated -->``.

    Raises:
        ValueError: ``text`` has no such block.
    """
    pattern = re.compile(
        rf"(<!-- generated: {re.escape(name)} -->\n)(.*?)(<!-- end generated -->)", re.DOTALL
    )
    if not pattern.search(text):
        raise ValueError(f"no block '<!-- generated: {name} -->' ... '<!-- end generated -->'")
    return pattern.sub(lambda m: m.group(1) + content.rstrip("\n") + "\n" + m.group(3), text)
