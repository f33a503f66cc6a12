"""The look every run figure shares: resolution, agent colours, canvas and legend row.

The drawing pieces that :mod:`quadmanip.analysis.figures` uses for each of its figures
(and the animations for their colours): :data:`DPI`, one colour per agent
(:func:`series_colors`, the same in the static figures and the animations), a
:class:`~matplotlib.figure.Figure` on its own Agg canvas with no pyplot
(:func:`new_figure`), the single legend in its own row under the axes
(:func:`legend_row`) and the "agent i" handles for it (:func:`agent_handles`, none past
:data:`MAX_LEGEND_AGENTS` agents), and the PNG writer every figure ends with
(:func:`save_png`). :mod:`~quadmanip.analysis.figures` re-exports
:data:`DPI`, :data:`MAX_LEGEND_AGENTS` and :func:`series_colors`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.image import imsave
from matplotlib.lines import Line2D

__all__ = [
    "DPI",
    "MAX_LEGEND_AGENTS",
    "agent_handles",
    "legend_row",
    "new_figure",
    "save_png",
    "series_colors",
]

DPI = 110
MAX_LEGEND_AGENTS = 12


def series_colors(n: int) -> list[Any]:
    """One colour per agent: tab10 up to ten, turbo sampled evenly beyond."""
    from matplotlib import colormaps

    cmap = colormaps["tab10"] if n <= 10 else colormaps["turbo"]
    if n <= 10:
        return [cmap(i) for i in range(n)]
    return [cmap(x) for x in np.linspace(0.05, 0.95, n)]


def new_figure(width: float, height: float) -> Figure:
    """A constrained-layout :class:`Figure` at :data:`DPI` on its own Agg canvas (no pyplot)."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def legend_row(fig: Figure, handles: list[Any], ncol: int) -> None:
    """One legend for the whole figure, in its own row under the axes (outside them)."""
    if handles:
        fig.legend(
            handles=handles,
            loc="outside lower center",
            ncol=max(1, ncol),
            fontsize="small",
            frameon=False,
        )


def agent_handles(n: int, colors: list[Any], **style: Any) -> list[Any]:
    """Legend lines "agent i", one per agent; none past :data:`MAX_LEGEND_AGENTS`."""
    if not 0 < n <= MAX_LEGEND_AGENTS:
        return []
    return [Line2D([], [], color=colors[i], label=f"agent {i + 1}", **style) for i in range(n)]


def save_png(fig: Figure, path: Path, tight: bool = False) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI` to ``path`` (a temporary file beside it, then
    moved onto it); return ``path``.

    One layout and one render: the Agg canvas draws the figure (its constrained layout runs
    first, two iterations of its own) and its buffer goes to the PNG encoder that
    ``savefig`` uses. ``Figure.savefig`` would draw it twice (a pass with rendering off,
    the layout again, then the real pass): a quarter of a figure's cost, for the same
    pixels (tests/unit/test_figure_save.py compares the two on every figure of a run).
    ``tight`` crops the empty margin that a 3-D axes leaves around its box; that crop
    needs ``savefig``'s own pass. The figure is not cleared afterwards (clearing re-creates
    every axis's ticks); it is garbage once its caller returns.
    """
    from quadmanip.io.results import atomic_output

    with atomic_output(path) as tmp:
        if tight:
            fig.savefig(tmp, format="png", dpi=DPI, bbox_inches="tight", pad_inches=0.15)
        else:
            canvas = fig.canvas
            assert isinstance(canvas, FigureCanvasAgg), "new_figure gives every figure Agg"
            canvas.draw()
            imsave(tmp, canvas.buffer_rgba(), format="png", origin="upper", dpi=DPI)
    return path
