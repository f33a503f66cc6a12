"""The formation's path against its reference (issue 14): ``tracking.png``.

Left: the formation's centre c(t) = mean_i(p_i − δ_i(t)) and the leader's r(t) seen from
above, with each agent's own path faint behind them; right: the altitude of both and the
tracking error ‖c − r‖ over time (analysis/tracking.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.lines import Line2D

from quadmanip.analysis.figure_style import DPI, legend_row, new_figure, series_colors
from quadmanip.analysis.tracking import offsets_at, reference_at
from quadmanip.io.results import atomic_output

__all__ = ["tracking_figure"]


def tracking_figure(result: Any, path: Path, title: str = "Formation tracking") -> Path:
    """Draw the centre's path and error against the reference into ``path`` (PNG)."""
    ref = reference_at(result)
    if ref is None:
        raise ValueError("tracking_figure: the run has no [reference]")
    t = np.asarray(result.time, dtype=float)
    p = np.asarray(result.positions, dtype=float)
    centre = (p - offsets_at(result)).mean(axis=1)
    err = np.linalg.norm(centre - ref, axis=1)
    colors = series_colors(p.shape[1])
    fig = new_figure(11.0, 5.4)
    engine = fig.get_layout_engine()
    if isinstance(engine, ConstrainedLayoutEngine):  # room for the right panels' labels
        engine.set(wspace=0.08)
    top = fig.add_subplot(1, 2, 1)
    for i in range(p.shape[1]):
        top.plot(p[:, i, 0], p[:, i, 1], color=colors[i], lw=0.8, alpha=0.35)
    top.plot(ref[:, 0], ref[:, 1], color="k", lw=2.6, alpha=0.35, label="reference r(t)")
    top.plot(centre[:, 0], centre[:, 1], color="C3", lw=1.2, ls="--", label="centre c(t)")
    top.plot(*ref[-1, 0:2], "o", color="k", mfc="none", ms=9, mew=1.6)
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_aspect("equal", adjustable="datalim")
    top.grid(True, alpha=0.3)
    top.set_title("seen from above", fontsize=10)
    alt = fig.add_subplot(2, 2, 2)
    alt.plot(t, ref[:, 2], color="k", lw=2.6, alpha=0.35)
    alt.plot(t, centre[:, 2], color="C3", lw=1.2, ls="--")
    alt.set_ylabel("z [m]")
    alt.grid(True, alpha=0.3)
    alt.tick_params(labelbottom=False)
    error = fig.add_subplot(2, 2, 4, sharex=alt)
    error.semilogy(t, np.maximum(err, 1e-6), color="C3", lw=1.2)
    error.set_xlabel("t [s]")
    error.set_ylabel("‖c − r‖ [m]")
    error.grid(True, which="both", alpha=0.3)
    fig.suptitle(title)
    handles = [
        Line2D([], [], color="k", lw=2.6, alpha=0.35, label="reference r(t)"),
        Line2D([], [], color="C3", lw=1.2, ls="--", label="formation centre c(t)"),
        Line2D([], [], color="0.5", lw=0.8, alpha=0.6, label="each agent"),
        Line2D([], [], ls="none", marker="o", color="k", mfc="none", label="r at the end"),
    ]
    legend_row(fig, handles, ncol=4)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    fig.clear()
    return path
