"""Figures of a partition: classes as bands of curves (the paper's Fig. 8), boxes in knot pairs."""

from __future__ import annotations

import itertools
import math
import os
from pathlib import Path

import numpy as np

from torchreal._plotting import colormap, save_figure, subplots
from torchreal.patterns.design import Dichotomy
from torchreal.patterns.partition import Partition

__all__ = ["plot_class_bands", "plot_class_boxes"]


def plot_class_bands(
    partition: Partition | Dichotomy,
    path: str | os.PathLike[str],
    *,
    x_label: str = "gimbal rate (mrad/s)",
    x_scale: float = 1e3,
    y_label: str = "damping torque (N m)",
) -> Path:
    """One panel per class: its band of curves inside the admissible region, with its samples.

    A box of knot values is a band of piecewise-linear curves whose edges are the curves through
    its two corners (interpolation weights are non-negative).
    """
    space = partition.space
    x = np.linspace(0.0, 1.05 * space.knots[-1], 200)
    cols = min(4, partition.num_classes)
    rows = math.ceil(partition.num_classes / cols)
    fig, axes = subplots(
        rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False, sharex=True, sharey=True
    )
    colours = colormap("tab20")
    for r, (ax, region) in enumerate(zip(axes.flat, partition.regions, strict=False)):
        ax.fill_between(
            x_scale * x, space.curve(space.lower, x), space.curve(space.upper, x), color="0.9"
        )
        ax.fill_between(
            x_scale * x,
            space.curve(region.lower, x),
            space.curve(region.upper, x),
            color=colours(r % 20),
            alpha=0.6,
        )
        if isinstance(partition, Dichotomy):
            for theta in partition.samples[partition.labels == r][:8]:
                ax.plot(x_scale * x, space.curve(theta, x), color="k", lw=0.4, alpha=0.5)
        ax.set_title(f"class {r}", fontsize=9)
    for ax in axes.flat[partition.num_classes :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(x_label)
    for ax in axes[:, 0]:
        ax.set_ylabel(y_label)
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
