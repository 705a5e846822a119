"""Small matplotlib helpers shared by the experiment reports.

Figures are made with :func:`new_figure`, which builds a
:class:`matplotlib.figure.Figure` on the Agg canvas directly (no ``pyplot``,
so no global figure registry, no GUI backend and nothing to close), in the
project's one style (:data:`STYLE`). :func:`save_figure` writes a PNG
atomically: to a temporary file in the target folder, then renamed over the
target, so a report folder never holds a half-written image.

Examples
--------
>>> import tempfile, pathlib
>>> fig, ax = new_figure()
>>> _ = ax.plot([0, 1], [0, 1], label="a line")
>>> label(ax, "time (s)", "position (µm)", title="example")
>>> path = save_figure(fig, pathlib.Path(tempfile.mkdtemp()) / "line.png")
>>> path.read_bytes()[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
True
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from piezotrack.errors import DataError
from piezotrack.io.atomic import atomic_write

__all__ = ["COLORS", "STYLE", "label", "new_figure", "save_figure"]

#: Line colours in the order reports use them (colour-blind safe, Okabe-Ito).
COLORS: tuple[str, ...] = (
    "#0072B2",  # blue
    "#D55E00",  # vermillion
    "#009E73",  # green
    "#CC79A7",  # purple
    "#E69F00",  # orange
    "#56B4E9",  # sky blue
    "#000000",  # black
)

#: The matplotlib settings every report figure is drawn with.
STYLE: Mapping[str, Any] = {
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.2,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.prop_cycle": matplotlib.cycler(color=list(COLORS)),
    "legend.frameon": False,
}

#: Width of a one-column figure, inches; taller layouts scale the height.
WIDTH_IN = 6.4


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    width_in: float = WIDTH_IN,
    height_in: float | None = None,
    **subplot_kw: Any,
) -> tuple[Figure, Any]:
    """A figure in the report style with a grid of axes, on the Agg canvas.

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    width_in : float
        Figure width, inches.
    height_in : float, optional
        Figure height, inches; by default 2.6 in per row (plus a margin).
    **subplot_kw
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``...).

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : Axes or ndarray of Axes
        As :meth:`~matplotlib.figure.Figure.subplots` returns them (squeezed).
    """
    if height_in is None:
        height_in = 2.6 * nrows + 0.6
    with matplotlib.rc_context(dict(STYLE)):
        fig = Figure(figsize=(width_in, height_in), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(nrows, ncols, **subplot_kw)
    # rc_context only applies while artists are created; keep the style for later ones.
    for ax in np.atleast_1d(axes).ravel():
        ax.set_prop_cycle(STYLE["axes.prop_cycle"])
    return fig, axes


def label(ax: Axes, xlabel: str, ylabel: str, *, title: str | None = None,
          legend: bool | None = None) -> None:
    """Label an axes; ``legend=None`` adds a legend when any line has a label."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend is None:
        legend = any(not h.get_label().startswith("_") for h in ax.get_lines())
    if legend:
        ax.legend(loc="best")


def save_figure(fig: Figure, path: str | os.PathLike, *, dpi: float | None = None) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically (temporary file, then rename).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or path-like
        Must end in ``.png``; missing folders are made.
    dpi : float, optional
        Resolution; :data:`STYLE`'s ``savefig.dpi`` by default.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    DataError
        If ``path`` does not end in ``.png``.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise DataError(f"cannot save a figure to {path}: give a file name ending in .png")
    with matplotlib.rc_context(dict(STYLE)), atomic_write(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=dpi or STYLE["savefig.dpi"])
    return path
