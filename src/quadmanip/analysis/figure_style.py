"""The look every run figure shares: resolution, agent colours, canvas and legend row.

The drawing pieces that :mod:`quadmanip.analysis.figures` uses for each of its figures
(and the animations for their colours): :data:`DPI`, one colour per agent
(:func:`series_colors`, the same in the static figures and the animations), a
:class:`~matplotlib.figure.Figure` on its own Agg canvas with no pyplot
(:func:`new_figure`), the single legend in its own row under the axes
(:func:`legend_row`) and the "agent i" handles for it (:func:`agent_handles`, none past
:data:`MAX_LEGEND_AGENTS` agents). :mod:`~quadmanip.analysis.figures` re-exports
:data:`DPI`, :data:`MAX_LEGEND_AGENTS` and :func:`series_colors`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

__all__ = [
    "DPI",
    "MAX_LEGEND_AGENTS",
    "agent_handles",
    "legend_row",
    "new_figure",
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
