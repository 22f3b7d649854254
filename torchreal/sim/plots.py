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

    Args:
        structure: the structure simulated.
        torques: (N, K) patterns at the knots.
        responses: (N, num_samples) their responses.
        path: image file to write (its suffix picks the format).
        labels: optional names of the N patterns.
    """
    torques, responses = np.atleast_2d(torques), np.atleast_2d(responses)
    space = structure.parameter_space
    rates = np.linspace(0.0, 1.05 * structure.knots[-1], 200)
    fig, (left, right) = subplots(1, 2, figsize=(12, 4.2), width_ratios=(1, 2))
    milli = 1e3 * rates  # rates in mrad/s keep the axis readable
    left.fill_between(
        milli,
        space.curve(space.lower, rates),
        space.curve(space.upper, rates),
        color="0.85",
        label="admissible region",
    )
    names = labels or [f"pattern {i}" for i in range(torques.shape[0])]
    for theta, response, name in zip(torques, responses, names, strict=True):
        (line,) = left.plot(milli, space.curve(theta, rates), label=name)
        right.plot(structure.time, response, lw=0.6, color=line.get_color(), label=name)
    left.plot(1e3 * structure.knots, np.zeros_like(structure.knots), "k|", ms=12, label="knots")
    left.set(xlabel="gimbal rate (mrad/s)", ylabel="damping torque (N m)", title="unknown f(w)")
    left.legend(fontsize=8)
    right.set(
        xlabel="time after servo shut-off (s)",
        ylabel="angular acceleration (rad/s$^2$)",
        title="free decay, solar-panel accelerometers",
    )
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)
