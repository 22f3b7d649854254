"""Matplotlib for files, never a screen, and never through pyplot.

Each figure gets an Agg canvas of its own, so drawing leaves the user's backend
(``matplotlib.use``) and pyplot's list of open figures as they were, and nothing needs closing:
a figure goes when its last reference does.

Matplotlib is imported on the first figure, not with this module: the modules that draw are
imported with their packages (:mod:`torchreal.evaluation`, :mod:`torchreal.inference`), and a
Dask worker or a realization without ``--plot`` should not pay for matplotlib's import.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.colors import Colormap
    from matplotlib.figure import Figure


def subplots(
    nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None, **kwargs: Any
) -> tuple[Figure, Any]:
    """A figure of ``nrows`` x ``ncols`` axes on an Agg canvas of its own, outside pyplot.

    Args:
        nrows: rows of axes.
        ncols: columns of axes.
        figsize: (width, height) of the figure, inches.
        **kwargs: passed to :meth:`matplotlib.figure.Figure.subplots` (``squeeze``,
            ``sharex``, ``sharey``, ``width_ratios``, ...).

    Returns:
        ``(figure, axes)``, the axes as :meth:`~matplotlib.figure.Figure.subplots` returns them.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize)
    FigureCanvasAgg(figure)  # attaches itself to the figure
    return figure, figure.subplots(nrows, ncols, **kwargs)


def colormap(name: str) -> Colormap:
    """Matplotlib's registered colormap ``name`` (such as ``"tab20"``)."""
    import matplotlib

    return matplotlib.colormaps[name]


def save_figure(figure: Figure, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Save ``figure`` to ``path`` (folders created; the suffix picks the format).

    Returns:
        Path: ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=dpi)
    return path


def per_curve(value: Any, defaults: list[Any]) -> list[Any]:
    """A figure's axis argument, one entry per curve of the unknown.

    A single label or scale is every curve's, a sequence gives one each, None ``defaults``.
    """
    if value is None:
        return list(defaults)
    if isinstance(value, str | int | float):
        return [value] * len(defaults)
    return list(value)
