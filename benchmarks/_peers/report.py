"""Tables and figures of ``benchmarks/accuracy.py``'s results (the JSON document, as a dict)."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path
from typing import Any

import numpy as np

from torchreal._plotting import save_figure, subplots

__all__ = ["format_tables", "plot", "reliability_path", "versions"]

PROTOCOLS = ("uniform", "centre")


def versions() -> dict[str, str | None]:
    """Installed versions of the packages the rows use (None: not installed)."""
    found: dict[str, str | None] = {}
    for name in ("torch", "scikit-learn", "sbi", "mujoco", "numpy"):
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = None
    return found


def _methods(result: dict[str, Any]) -> list[str]:
    names: list[str] = []
    for protocol in PROTOCOLS:
        names += [name for name in result[protocol] if name not in names]
    return names


def _cell(value: float | None, width: int, digits: int = 1, scale: float = 100.0) -> str:
    return f"{'-':>{width}}" if value is None else f"{scale * value:{width}.{digits}f}"


def _accuracy_table(title: str, rows: dict[str, dict[str, float]], keys: list[str]) -> str:
    width = max([len(name) for name in rows] + [6])
    columns = [max(len(key), 6) for key in keys]
    head = "  ".join(f"{key:>{w}}" for key, w in zip(keys, columns, strict=True))
    lines = [title, f"  {'method':<{width}}  {head}"]
    for name, row in rows.items():
        cells = "  ".join(_cell(row.get(key), w) for key, w in zip(keys, columns, strict=True))
        lines.append(f"  {name:<{width}}  {cells}")
    return "\n".join(lines)


def format_tables(result: dict[str, Any]) -> str:
    """One accuracy table per protocol (percent), the matched tables, calibration and seconds."""
    names = _methods(result)
    width = max(len(name) for name in names) if names else 10
    keys = result["settings"]
    blocks = [
        f"{result['num_classes']} classes, {result['num_test']} cases per protocol, "
        f"{result['noise_draws']} noise draws per case, percent correct; "
        f"wall {result['wall_seconds']:.0f} s"
    ]
    for protocol in PROTOCOLS:
        blocks.append(_accuracy_table(f"{protocol}:", result[protocol], keys))
    for slow, matched in result.get("matched", {}).items():
        for protocol in PROTOCOLS:
            title = (
                f"{protocol}, on the records {slow} saw (the first {matched['cases']} cases, "
                f"{matched['draws']} draw):"
            )
            blocks.append(_accuracy_table(title, matched[protocol], keys))
    level = 100 * next((s["level"] for s in result["sets"].values()), 0.9)
    header = (
        f"  {'method':<{width}}  {'ECE':>6}  {f'{level:.0f}% set':>8}  {'hit':>6}  "
        f"{'fit s':>8}  {'s/response':>10}  {'records':>7}  note"
    )
    lines = ["calibration (all records of both protocols), sets and seconds:", header]
    for name in names:
        sets = result["sets"].get(name, {})
        seconds = result["seconds"].get(name, {})
        fit, per = seconds.get("fit"), seconds.get("per_response")
        records = result["records"].get(name, {}).get("total")
        lines.append(
            f"  {name:<{width}}  {_cell(result['calibration'].get(name), 6, 3, 1.0)}  "
            f"{_cell(sets.get('size'), 8, 2, 1.0)}  {_cell(sets.get('hit_rate'), 6)}  "
            f"{_cell(fit, 8, 1, 1.0)}  {_cell(per, 10, 5, 1.0)}  "
            f"{'-' if records is None else records:>7}  {result['notes'].get(name, '')}"
        )
    blocks.append("\n".join(lines))
    for name, summary in result.get("refinement", {}).items():
        blocks.append(
            f"{name}: {summary['mean_simulations']:.1f} simulations and "
            f"{summary['mean_seconds']:.2f} s a record; {summary['band']} holds "
            f"{100 * summary['knot_coverage']:.1f}% of the true knot values "
            f"({100 * summary['all_knots_coverage']:.1f}% of records at every knot), "
            f"{100 * summary['band_width']:.1f}% of the range wide; the estimate is off by "
            f"{100 * summary['estimate_error']:.1f}% of the range; coverage per knot "
            + ", ".join(f"{100 * c:.0f}%" for c in summary["knot_coverage_per_knot"])
            + "; per setting "
            + ", ".join(
                f"{k} {100 * c:.0f}%" for k, c in summary["knot_coverage_per_setting"].items()
            )
        )
    return "\n\n".join(blocks)


def reliability_path(path: Path) -> Path:
    """``accuracy.png`` -> ``accuracy_reliability.png``."""
    return path.with_name(f"{path.stem}_reliability{path.suffix}")


def plot(result: dict[str, Any], path: Path) -> list[Path]:
    """Accuracy against the noise per method and protocol; reliability diagrams beside it."""
    names = _methods(result)
    tables = [
        ("Table 1: white noise, SNR", [k for k in result["settings"] if "%" not in k]),
        ("Table 2: proportional noise, level/MNL", [k for k in result["settings"] if "%" in k]),
    ]
    tables = [(title, keys) for title, keys in tables if keys]
    most = max((r.get("total", 0) for r in result.get("records", {}).values()), default=0)
    fig, axes = subplots(
        len(PROTOCOLS), len(tables), figsize=(6 * len(tables), 7), squeeze=False, sharey=True
    )
    for row, protocol in enumerate(PROTOCOLS):
        for column, (title, keys) in enumerate(tables):
            ax = axes[row, column]
            for n, name in enumerate(names):
                values = [result[protocol].get(name, {}).get(key) for key in keys]
                y = [np.nan if v is None else 100 * v for v in values]
                style = "--" if name == "bayes-estimate" else "-"
                label = name
                seen = result.get("records", {}).get(name, {}).get("total")
                if seen is not None and seen < most:  # a slow row: say how little it saw
                    label, style = f"{name} ({seen} records)", ":"
                ax.plot(range(len(keys)), y, style, marker="o", color=f"C{n % 10}", label=label)
            ax.set_xticks(range(len(keys)), keys, rotation=30 if column else 0)
            ax.set_title(f"{protocol}: {title}", fontsize=10)
            ax.grid(alpha=0.3)
            if column == 0:
                ax.set_ylabel("percent correct")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="center right")
    fig.tight_layout(rect=(0, 0, 0.83, 1))
    written = [save_figure(fig, path)]

    calibrated = list(result["reliability"])
    if calibrated:
        cols = min(4, len(calibrated))
        rows = -(-len(calibrated) // cols)
        fig, axes = subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
        for ax in axes.flat[len(calibrated) :]:
            ax.axis("off")
        for ax, name in zip(axes.flat, calibrated, strict=False):
            bins = result["reliability"][name]
            edges = np.asarray(bins["edges"])
            accuracy = np.array([np.nan if a is None else a for a in bins["accuracy"]])
            confidence = np.array([np.nan if c is None else c for c in bins["confidence"]])
            ax.bar(
                edges[:-1],
                accuracy,
                width=np.diff(edges),
                align="edge",
                alpha=0.6,
                edgecolor="k",
                label="accuracy",
            )
            ax.plot(confidence, accuracy, "o", color="C3", ms=3, label="at the mean confidence")
            for left, count in zip(edges[:-1], bins["count"], strict=True):
                if count:  # records in the bin, at its foot
                    ax.text(left + 0.05, 0.02, str(count), ha="center", fontsize=6, rotation=90)
            ax.plot([0, 1], [0, 1], "k--", lw=0.8)
            ax.set(xlim=(0, 1), ylim=(0, 1), xlabel="confidence", ylabel="accuracy")
            ax.set_title(f"{name}\nECE {result['calibration'][name]:.3f}", fontsize=9)
        axes[0, 0].legend(fontsize=7, loc="upper left")
        fig.tight_layout()
        written.append(save_figure(fig, reliability_path(path)))
    return written
