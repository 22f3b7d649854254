"""The README's result tables, rendered from a training job's ``results.json``.

The README shows numbers; these functions make them, so that a table can be regenerated from
the committed results (``scripts/readme_tables.py``) and a test can check that the README
still agrees with them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from torchreal.evaluation import PAPER_TABLE1, PAPER_TABLE2, PROPORTIONAL_FLOORS

__all__ = [
    "accuracy_markdown",
    "curves_markdown",
    "markdown_tables",
    "refinement_markdown",
    "replace_block",
]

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


def _cell(value: Any, digits: int = 1, scale: float = 100.0) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{scale * value:.{digits}f}"


def accuracy_markdown(results: Mapping[str, Any], *, matched: str | None = None) -> str:
    """``benchmarks/accuracy.py``'s JSON as Markdown: accuracy per protocol, then the costs.

    One table per protocol (methods as rows, Table 1's SNRs and Table 2's settings as
    columns, percent correct), then expected calibration error, the smallest 90 % class sets
    (mean size, hit rate), fit seconds, seconds per response and the records each saw.

    Args:
        results: the JSON.
        matched: a method that saw a subset of the records (``torchreal-refine``): show every
            method's accuracy on exactly that subset instead (``results["matched"]``), and no
            cost table.
    """
    blocks = []
    for protocol in ("uniform", "centre"):
        rows = results[protocol] if matched is None else results["matched"][matched][protocol]
        settings = list(results.get("settings") or next(iter(rows.values())))
        lines = [_line([f"{protocol}, method", *settings]), _line(["---"] * (len(settings) + 1))]
        records = results.get("records", {})
        least = records.get(matched, {}).get("total", 0) if matched is not None else 0
        for method, values in rows.items():
            if records.get(method, {}).get("total", least) < least:
                continue  # saw fewer records than the subset: it has no number on all of them
            lines.append(_line([method, *(_cell(values.get(key)) for key in settings)]))
        blocks.append("\n".join(lines))
    if matched is not None:
        return "\n\n".join(blocks)
    header = ["method", "ECE", "90 % set: size", "hit %", "fit s", "s / response", "records"]
    lines = [_line(header), _line(["---"] * len(header))]
    for method in results["uniform"]:
        sets = results.get("sets", {}).get(method) or {}
        seconds = results.get("seconds", {}).get(method) or {}
        records = results.get("records", {}).get(method) or {}
        ece = results.get("calibration", {}).get(method)
        fit, per = seconds.get("fit"), seconds.get("per_response")
        lines.append(
            _line(
                [
                    method,
                    "-" if ece is None else f"{ece:.3f}",
                    "-" if not sets else f"{sets['size']:.2f}",
                    _cell(sets.get("hit_rate")) if sets else "-",
                    "-" if fit is None else f"{fit:.1f}",
                    "-" if per is None else f"{per:.3g}",
                    str(records.get("total", "-")),
                ]
            )
        )
    blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def refinement_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/refinement.py``'s JSON: the rounds and the fit, per simulation spent."""
    header = ["", "simulations", "band width", "band holds the truth %", "curve error"]
    lines = [_line(header), _line(["---"] * len(header))]
    for name, row in results["summary"].items():
        lines.append(
            _line(
                [
                    name,
                    f"{row['simulations']:.0f}",
                    f"{row['band_width']:.3f}",
                    _cell(row["band_holds_truth"], 0),
                    f"{row['curve_error']:.4f}",
                ]
            )
        )
    return "\n".join(lines)


def curves_markdown(results: Mapping[str, Any]) -> str:
    """``benchmarks/curves.py``'s JSON: curve errors on smooth curves and band coverage."""
    first = next(iter(results["snrs"].values()))
    names = list(first["curve_error"])
    header = ["SNR", *names, "band holds %", "band holds % (finer knots)"]
    lines = [_line(header), _line(["---"] * len(header))]
    for snr, row in results["snrs"].items():
        errors = [f"{row['curve_error'][name]:.4f}" for name in names]
        coverage = [_cell(row["band_coverage"], 0), _cell(row["band_coverage_fine"], 0)]
        lines.append(_line([snr, *errors, *coverage]))
    return "\n".join(lines)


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
