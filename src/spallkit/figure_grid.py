"""Figure plumbing shared by the paper's figures and the estimator's plot.

Figures are built on :class:`matplotlib.figure.Figure` directly, without pyplot, so no GUI
backend is involved (PNG is rendered by Agg), and every drawing function can be handed the
axes to draw on instead (python-control's ``*_plot(data, ax=None)`` convention).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

PANEL = "abcdef"


def new_axes(axes, nrows: int, ncols: int, figsize: tuple[float, float], **kw):
    """The figure and an ``(nrows, ncols)`` array of axes: given ones, or a new figure."""
    if axes is not None:
        grid = np.asarray(axes, dtype=object).reshape(nrows, ncols)
        return grid.flat[0].figure, grid
    fig = Figure(figsize=figsize, layout="constrained")
    grid = np.asarray(fig.subplots(nrows, ncols, squeeze=False, **kw), dtype=object)
    return fig, grid


def panel_title(ax, letter: str, text: str) -> None:
    ax.set_title(f"({letter}) {text}", loc="left", fontsize="medium")
