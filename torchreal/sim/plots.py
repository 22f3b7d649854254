"""Figures of simulated responses (the paper's Fig. 5) and of the unknown's bounds (Fig. 7)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from torchreal._plotting import save_figure, subplots
from torchreal.sim.structure import Structure

__all__ = ["plot_responses"]


def plot_responses(
    structure: Structure,
    torques: ArrayLike,
    responses: ArrayLike,
    path: str | os.PathLike[str],
    labels: list[str] | None = None,
) -> Path:
    """Save a figure of the unknown's curves inside its bounds and the responses they give.

    The axes are the structure's: :meth:`~torchreal.sim.Structure.axis_labels` for each curve
    of the unknown (a panel each) and :attr:`~torchreal.sim.Structure.response_label`.

    Args:
        structure: the structure simulated.
        torques: (N, K) patterns at the knots.
        responses: (N, num_samples) their responses.
        path: image file to write (its suffix picks the format).
        labels: optional names of the N patterns.
    """
    torques, responses = np.atleast_2d(torques), np.atleast_2d(responses)
    space = structure.parameter_space
    count = space.num_curves
    fig, axes = subplots(
        1, count + 1, figsize=(4 * count + 8, 4.2), width_ratios=(1,) * count + (2,)
    )
    names = labels or [f"pattern {i}" for i in range(torques.shape[0])]
    right = axes[-1]
    for index, (left, part) in enumerate(zip(axes[:-1], space.segments, strict=True)):
        x_label, scale, y_label = structure.axis_labels(None if count == 1 else index)
        knots = space.knots[part]
        rates = np.linspace(0.0, 1.05 * knots[-1], 200)
        left.fill_between(
            scale * rates,
            space.curve(space.lower, rates, index=index),
            space.curve(space.upper, rates, index=index),
            color="0.85",
            label="admissible region",
        )
        for n, theta in enumerate(torques):
            left.plot(scale * rates, space.curve(theta, rates, index=index), color=f"C{n % 10}")
        left.plot(scale * knots, np.zeros_like(knots), "k|", ms=12, label="knots")
        left.set(xlabel=x_label, ylabel=y_label, title="the unknown's curves")
        left.legend(fontsize=8)
    for n, (response, name) in enumerate(zip(responses, names, strict=True)):
        right.plot(structure.time, response, lw=0.6, color=f"C{n % 10}", label=name)
    right.set(
        xlabel="time after the release (s)",
        ylabel=structure.response_label,
        title="free decay",
    )
    right.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)
