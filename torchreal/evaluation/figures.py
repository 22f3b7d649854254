"""The training job's figures: the paper's Figs. 5, 6, 8, 9 and 10, a confusion matrix, accuracy.

Plain inputs (a structure, the classes, a classifier, labelled responses and the results), so
any run can draw them, not only the Lightning job.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from torchreal._plotting import save_figure, subplots
from torchreal.data import GaussianNoise, ProportionalNoise
from torchreal.evaluation.tables import (
    PAPER_TABLE1,
    PROPORTIONAL_FLOORS,
    bayes_estimate,
    proportional_floors,
)
from torchreal.features import LogPowerDecay
from torchreal.nn import RealizationClassifier
from torchreal.patterns import Dichotomy, Partition
from torchreal.patterns.plots import plot_class_bands
from torchreal.sim import Structure

__all__ = ["write_figures"]


def _plot_responses(
    structure: Structure,
    features: LogPowerDecay,
    clean: Tensor,
    rms: float,
    out: Path,
    *,
    paper: bool,
) -> None:
    generator = torch.Generator().manual_seed(0)
    window = int(features.window_samples)  # the proportional noise follows the features' window
    figure = (lambda number: f" (Fig. {number})") if paper else (lambda number: "")
    # Fig. 10's floor, the paper's 1e-4 rad/s^2 on the station; another structure's is as far
    # below its own rms (Table 2's floors, proportional_floors).
    (floor,) = proportional_floors(rms, station=paper, floors=PROPORTIONAL_FLOORS[-1:])
    mnl = "1e-4" if paper else f"{floor:.2g}"
    noisy = {
        f"SNR 15{figure(9)}": GaussianNoise(std=rms / 15)(clean, generator),
        f"10 %, MNL {mnl}{figure(10)}": ProportionalNoise(0.10, floor, window)(clean, generator),
        f"20 %, MNL {mnl}{figure(10)}": ProportionalNoise(0.20, floor, window)(clean, generator),
    }
    fig, axes = subplots(len(noisy) + 1, 1, figsize=(10, 8), sharex=True, sharey=True)
    axes[0].plot(structure.time, clean, lw=0.5)
    axes[0].set_title(f"clean response{figure(5)}")
    for ax, (name, x) in zip(axes[1:], noisy.items(), strict=True):
        ax.plot(structure.time, x, lw=0.5)
        ax.set_title(name)
    axes[-1].set_xlabel("time after the release (s)")
    axes[len(axes) // 2].set_ylabel(structure.response_label)
    fig.tight_layout()
    save_figure(fig, out / "response.png")

    with torch.no_grad():
        rows = features(torch.stack([clean, *noisy.values()])).numpy()
    fig, ax = subplots(figsize=(8, 4))
    for name, row in zip(["clean", *noisy], rows, strict=True):
        ax.plot(row, label=name)
    ax.set(
        xlabel=f"sample (of {rows.shape[-1]})",
        ylabel="s(t) = moving average of log q(t)",
        title=f"log-power decay{figure(6)}",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "log_power_decay.png")


def _plot_confusion(
    classifier: RealizationClassifier,
    uniform: tuple[Tensor, Tensor],
    num_classes: int,
    rms: float,
    variant: str,
    out: Path,
) -> None:
    x, y = uniform
    with torch.no_grad():
        predicted = classifier(GaussianNoise(std=rms / 15)(x, torch.Generator().manual_seed(1)))
    matrix = np.zeros((num_classes, num_classes), dtype=int)
    np.add.at(matrix, (y.numpy(), predicted.numpy()), 1)
    fig, ax = subplots(figsize=(6, 5))
    image = ax.imshow(matrix, cmap="Blues")
    fig.colorbar(image, ax=ax)
    ax.set(
        xlabel="predicted class",
        ylabel="true class",
        title=f"confusion, uniform test set, SNR 15, {variant}",
    )
    fig.tight_layout()
    save_figure(fig, out / "confusion.png")


def _plot_accuracy(results: dict[str, Any], out: Path, *, paper: bool) -> None:
    fig, ax = subplots(figsize=(7, 4.5))
    if paper:  # the paper's Table 1 is the station's
        finite = [row for row in PAPER_TABLE1 if not math.isinf(row)]
        ax.plot(finite, [PAPER_TABLE1[s] for s in finite], "ks--", label="paper, Table 1")
    variant = results["variant"]
    for key in (variant, "faithful" if variant != "faithful" else "noise_aware"):
        for name, style in (("uniform", "o-"), ("centre", "^-")):
            rows = [r for r in results[key][name]["fixed_noise"] if r["snr"] != "inf"]
            ax.plot(
                [r["snr"] for r in rows],
                [100 * r["accuracy"] for r in rows],
                style,
                label=f"{key}, {name}",
            )
    for name in ("uniform", "centre"):
        rows = [r for r in bayes_estimate(results)[name] if r["snr"] != "inf"]
        ax.plot(
            [r["snr"] for r in rows],
            [100 * r["accuracy"] for r in rows],
            ":",
            label=f"Bayes estimate, {name}",
        )
    ax.set(
        xlabel="SNR (rms signal / rms noise)",
        ylabel="percent correct",
        title="accuracy against SNR",
        ylim=(0, 102),
    )
    ax.invert_xaxis()
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "accuracy_vs_snr.png")


def write_figures(
    out: str | Path,
    *,
    structure: Structure,
    classes: Partition | Dichotomy,
    classifier: RealizationClassifier,
    uniform: tuple[Tensor, Tensor],
    results: dict[str, Any],
) -> None:
    """Write the job's five figures to ``out``.

    ``response.png`` (a clean and noisy response), ``log_power_decay.png`` (their features, as
    the classifier computes them), ``classes.png``, ``confusion.png`` and ``accuracy_vs_snr.png``.

    Args:
        out: the directory.
        structure: the structure (its time axis, dt and axis labels).
        classes: the pattern classes (a dichotomy also draws its samples).
        classifier: the shipped classifier (the confusion matrix).
        uniform: (clean responses (N, T), labels (N,)) of the uniform test set.
        results: the job's results (``variant``, the tables, ``reference_rms``, and
            ``structure``: the paper's figure numbers and Table 1 are drawn for the station
            only).
    """
    out = Path(out)
    rms = float(results["reference_rms"])
    # The paper's figures and Table 1 are the station's (results before 0.3 name no structure).
    paper = results.get("structure", "station") == "station"
    _plot_responses(structure, classifier.features, uniform[0][0], rms, out, paper=paper)
    x_labels, x_scales, y_labels = zip(
        *(structure.axis_labels(c) for c in range(len(structure.curves))), strict=True
    )
    plot_class_bands(
        classes, out / "classes.png", x_label=x_labels, x_scale=x_scales, y_label=y_labels
    )
    _plot_confusion(
        classifier.cpu().eval(), uniform, classes.num_classes, rms, results["variant"], out
    )
    _plot_accuracy(results, out, paper=paper)
