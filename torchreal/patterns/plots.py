"""Figures of a partition: classes as bands of curves (the paper's Fig. 8), boxes in knot pairs."""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from torchreal._plotting import colormap, per_curve, save_figure, subplots
from torchreal.patterns.design import Dichotomy
from torchreal.patterns.partition import Partition

__all__ = ["plot_class_bands", "plot_class_boxes"]


def plot_class_bands(
    partition: Partition | Dichotomy,
    path: str | os.PathLike[str],
    *,
    x_label: str | Sequence[str] | None = None,
    x_scale: float | Sequence[float] | None = None,
    y_label: str | Sequence[str] | None = None,
) -> Path:
    """One panel per class: its band of curves inside the admissible region, with its samples.

    A box of knot values is a band of piecewise-linear curves whose edges are the curves through
    its two corners (interpolation weights are non-negative). An unknown of several curves
    draws each class as one panel per curve, side by side; the labels are then one per curve.
    The labels default to "rate" and "f(rate)" at scale 1. A partition knows no structure:
    pass its labels, ``zip(*(structure.axis_labels(c) for c
    in range(len(structure.curves))))`` (:meth:`torchreal.sim.Structure.axis_labels`).
    """
    space = partition.space
    count = space.num_curves
    labels = list(
        zip(
            per_curve(x_label, ["rate"] * count),
            per_curve(x_scale, [1.0] * count),
            per_curve(y_label, ["f(rate)"] * count),
            strict=True,
        )
    )
    grids = [np.linspace(0.0, 1.05 * space.knots[part][-1], 200) for part in space.segments]
    per_row = max(1, 4 // count)
    cols = count * min(per_row, partition.num_classes)
    rows = math.ceil(partition.num_classes / min(per_row, partition.num_classes))
    fig, axes = subplots(
        rows,
        cols,
        figsize=(3.2 * cols, 2.6 * rows),
        squeeze=False,
        sharex="col",
        sharey="col" if count > 1 else True,
    )
    colours = colormap("tab20")
    panels = axes.reshape(-1, count)
    for r, (row, region) in enumerate(zip(panels, partition.regions, strict=False)):
        for c, (ax, x) in enumerate(zip(row, grids, strict=True)):
            scale = labels[c][1]
            ax.fill_between(
                scale * x,
                space.curve(space.lower, x, index=c),
                space.curve(space.upper, x, index=c),
                color="0.9",
            )
            ax.fill_between(
                scale * x,
                space.curve(region.lower, x, index=c),
                space.curve(region.upper, x, index=c),
                color=colours(r % 20),
                alpha=0.6,
            )
            if isinstance(partition, Dichotomy):
                for theta in partition.samples[partition.labels == r][:8]:
                    ax.plot(scale * x, space.curve(theta, x, index=c), color="k", lw=0.4, alpha=0.5)
            ax.set_title(f"class {r}", fontsize=9)
    for row in panels[partition.num_classes :]:
        for ax in row:
            ax.set_visible(False)
    for j, ax in enumerate(axes[-1]):
        ax.set_xlabel(labels[j % count][0])
    for row in axes:
        for j in range(count):  # the first class of each row names every curve's ordinate
            row[j].set_ylabel(labels[j][2])
    fig.suptitle(f"{partition.num_classes} pattern classes of the top-down dichotomy")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_class_boxes(partition: Partition | Dichotomy, path: str | os.PathLike[str]) -> Path:
    """The regions projected on every pair of knot axes, a dichotomy's samples coloured by class."""
    pairs = list(itertools.combinations(range(partition.space.dim), 2))
    cols = min(3, len(pairs)) or 1
    rows = max(math.ceil(len(pairs) / cols), 1)
    fig, axes = subplots(rows, cols, figsize=(3.6 * cols, 3.2 * rows), squeeze=False)
    colours = colormap("tab20")
    for ax, (i, j) in zip(axes.flat, pairs, strict=False):
        for r, region in enumerate(partition.regions):
            (x0, y0), (x1, y1) = (region.lower[[i, j]], region.upper[[i, j]])
            ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color=colours(r % 20), lw=1.0)
        if isinstance(partition, Dichotomy):
            ax.scatter(
                partition.samples[:, i],
                partition.samples[:, j],
                s=3,
                c=[colours(r % 20) for r in partition.labels],
            )
        ax.set(xlabel=f"f(x{i + 1})", ylabel=f"f(x{j + 1})")
    for ax in axes.flat[len(pairs) :]:
        ax.set_visible(False)
    fig.suptitle("classes as boxes, projected on pairs of knot values")
    fig.tight_layout()
    return save_figure(fig, path)
