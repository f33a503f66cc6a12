"""clearance.png: how close the robots came, centres and whole bodies, over time.

Top: the smallest distance between two quadrotor centres, with r (safe) and R
(detection). Bottom: the smallest clearance between bodies of different agents
(:mod:`quadmanip.analysis.clearance`) with zero marked and its minimum annotated, and the
facing-edge gap of each pair of plates meant to be assembled (dashed, from when both arms
are within :data:`ARM_TOLERANCE` of their final targets).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.analysis.clearance_report import clearance_report
from quadmanip.analysis.figure_style import legend_row, new_figure, save_png
from quadmanip.io.derived import pair_minimum

FIGURE_NAME = "clearance.png"
ARM_TOLERANCE = 0.05  # rad: the assembly gaps are drawn once the arms are this near α_d
GAP_COLORS = ["tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive"]

__all__ = ["FIGURE_NAME", "clearance_figure"]


def clearance_figure(result: Any, path: Path) -> Path:
    """Draw the clearance figure of ``result`` into ``path``; return it."""
    from quadmanip.analysis.figures import figure_title  # figures lists this one

    t = np.asarray(result.time, dtype=float)
    dmin, _ = pair_minimum(result)
    report = clearance_report(result)
    fig = new_figure(7.5, 5.6)
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(t, dmin, color="k", lw=1.4, label="min centre distance")
    r, big_r = float(result.safe_distance), float(result.detection_radius)
    top.axhline(r, color="tab:red", ls="--", lw=1.2, label=f"r = {r:g} m (safe)")
    top.axhline(big_r, color="tab:gray", ls="--", lw=1.2, label=f"R = {big_r:g} m")
    top.set_ylabel("centres [m]")
    top.set_ylim(bottom=0.0)
    handles = [*top.get_legend_handles_labels()[0]]
    if report is not None:
        trace = report.trace
        bottom.plot(t, trace.value, color="tab:blue", lw=1.4, label="min body clearance")
        finite = np.where(np.isfinite(trace.value), trace.value, np.inf)
        k = int(np.argmin(finite))
        if np.isfinite(finite[k]):
            i, j = (int(x) + 1 for x in trace.agents[k])
            a, b = (trace.names[int(x)] for x in trace.bodies[k])
            bottom.plot(t[k], finite[k], "o", color="tab:blue", ms=5)
            bottom.annotate(
                f"{finite[k]:.3f} m: {a} of {i}, {b} of {j}",
                (t[k], finite[k]),
                textcoords="offset points",
                xytext=(6, 8),
                fontsize=8,
            )
        # A gap between facing edges means something once the arms hold the plates as
        # at the goal: drawn from when both agents' joints are within ARM_TOLERANCE.
        alpha = np.asarray(result.joints, dtype=float)
        target = np.asarray(result.joint_targets, dtype=float)[-1]
        off = np.abs(alpha - target).max(axis=-1) if alpha.shape[-1] else np.zeros(alpha.shape[:2])
        for c, (i, j) in enumerate(report.gap_pairs):
            held = np.maximum(off[:, i], off[:, j]) <= ARM_TOLERANCE
            bottom.plot(
                t,
                np.where(held, report.gaps[:, c], np.nan),
                color=GAP_COLORS[c % len(GAP_COLORS)],
                ls="--",
                lw=1.1,
                label=f"assembly gap {i + 1}-{j + 1}",
            )
    bottom.axhline(0.0, color="tab:red", ls="-", lw=1.0, label="0 (contact)")
    bottom.set_ylabel("bodies [m]")
    bottom.set_xlabel("t [s]")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    handles += [*bottom.get_legend_handles_labels()[0]]
    fig.suptitle(figure_title(result.scenario, "Clearance of centres and bodies", "clearance"))
    legend_row(fig, handles, ncol=min(len(handles), 4))
    return save_png(fig, path)
