"""The figures of one run (the kind of the paper's Sec. 5, Figs. 4-17), as PNG files.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, never
through pyplot, so nothing is shown, no global backend is switched and no figure outlives
its function. Files are named by what they show (``positions.png``, ``thrusts.png``, …,
:data:`FIGURE_NAMES`); every title names the run (its scenario name), and only the
paper's own examples (:data:`PAPER_FIGURES`) add "(cf. paper Fig. N)". Legends sit
outside the axes, so they never cover data.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from functools import partial
from itertools import combinations
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from quadmanip.analysis.clearance_figure import clearance_figure
from quadmanip.analysis.figure_style import (
    DPI,
    MAX_LEGEND_AGENTS,
    agent_handles,
    legend_row,
    new_figure,
    save_png,
    series_colors,
)
from quadmanip.analysis.geometry import (
    ROTOR_RADIUS_FRACTION,
    has_component,
    nice_bounds,
    robot_for_scenario,
    rotor_rings,
    scenario_get,
    skeleton,
)
from quadmanip.analysis.tracking import reference_at
from quadmanip.analysis.tracking_figure import tracking_figure

if TYPE_CHECKING:
    from quadmanip.analysis.figure_workers import FigureWorkers

MAX_LEGEND_PAIRS = 10
MAX_THRUST_PANELS = 16
#: The thrust plot gets a zoomed panel per agent when the full range is more than this
#: many times the range of the zoom (the 5th-95th percentile, padded): spikes of
#: hundreds of newtons would otherwise flatten the few-newton hover level to a line.
ZOOM_RATIO = 4.0
ZOOM_PERCENTILES = (5.0, 95.0)
TITLE_WRAP = 64  # characters: a longer title puts the run's name on a second line

#: Content -> file name, in the order they are drawn.
FIGURES = {
    "trajectory": "trajectory.png",
    "distances": "distances.png",
    "clearance": "clearance.png",
    "tracking": "tracking.png",
    "positions": "positions.png",
    "euler": "euler.png",
    "joints": "joints.png",
    "torques": "torques.png",
    "thrusts": "thrusts.png",
    "start_3d": "start_3d.png",
    "end_3d": "end_3d.png",
}
FIGURE_NAMES = tuple(FIGURES.values())
#: The names earlier versions gave them; writing a run over an old folder removes these.
LEGACY_FIGURE_NAMES = (
    "fig04_trajectory.png",
    "fig05_distances.png",
    "fig06_positions.png",
    "fig07_euler.png",
    "fig08_joints.png",
    "fig09_torques.png",
    "fig10_thrusts.png",
    "fig11_start_3d.png",
    "fig12_end_3d.png",
)
_EXAMPLE1 = {
    "trajectory": 4,
    "distances": 5,
    "positions": 6,
    "euler": 7,
    "joints": 8,
    "torques": 9,
    "thrusts": 10,
}
_EXAMPLE2 = {
    "start_3d": 11,
    "end_3d": 12,
    "positions": 13,
    "euler": 14,
    "joints": 15,
    "torques": 16,
    "thrusts": 17,
}
#: The paper's figure number of each content, for the built-in scenarios of its examples
#: (Sec. 5.1, Figs. 4-10; Sec. 5.2, Figs. 11-17). Other runs get no figure numbers.
PAPER_FIGURES: dict[str, dict[str, int]] = {
    "example1": _EXAMPLE1,
    "example2": _EXAMPLE2,
    "example2-smooth": _EXAMPLE2,
}

__all__ = [
    "DPI",
    "FIGURES",
    "FIGURE_NAMES",
    "LEGACY_FIGURE_NAMES",
    "MAX_LEGEND_AGENTS",
    "PAPER_FIGURES",
    "figure_jobs",
    "figure_title",
    "paper_figures",
    "robot_for",
    "series_colors",
    "snapshot_3d",
    "thrust_zoom",
]


# ----------------------------------------------------------------- helpers
def _has_component(result: Any) -> bool:
    return has_component(result.scenario)


def _save(fig: Figure, path: Path, tight: bool = False) -> Path:
    """Save as PNG (:func:`~quadmanip.analysis.figure_style.save_png`: atomic, one render).

    ``tight`` crops the empty margin that a 3-D axes leaves around its box.
    """
    return save_png(fig, path, tight=tight)


def figure_title(scenario: Any, what: str, content: str) -> str:
    """``what — NAME``, plus ``(cf. paper Fig. N)`` for the paper's own examples."""
    name = str(scenario_get(scenario, "name", default="") or "")
    number = PAPER_FIGURES.get(name, {}).get(content)
    tail = f" (cf. paper Fig. {number})" if number is not None else ""
    if not name:
        return what + tail
    title = f"{what} — {name}{tail}"
    return f"{what}\n{name}{tail}" if len(title) > TITLE_WRAP else title


def _title(result: Any, what: str, content: str) -> str:
    return figure_title(result.scenario, what, content)


# ----------------------------------------------------------------- 2-D figures
def _fig_trajectory(result: Any, path: Path) -> Path:
    p = np.asarray(result.positions, dtype=float)
    n = p.shape[1]
    colors = series_colors(n)
    fig = new_figure(6.4, 6.6)
    ax = fig.add_subplot()
    for i in range(n):
        ax.plot(p[:, i, 0], p[:, i, 1], color=colors[i], lw=1.5)
        ax.plot(p[0, i, 0], p[0, i, 1], "s", color=colors[i], ms=8, mfc="none", mew=1.8)
        ax.plot(p[-1, i, 0], p[-1, i, 1], "o", color=colors[i], ms=8, mfc="none", mew=1.8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    fig.suptitle(_title(result, "Planar trajectory", "trajectory"))
    handles = agent_handles(n, colors, lw=1.5) + [
        Line2D([], [], ls="none", marker="s", color="k", mfc="none", label="start"),
        Line2D([], [], ls="none", marker="o", color="k", mfc="none", label="end"),
    ]
    legend_row(fig, handles, ncol=min(len(handles), 6))
    return _save(fig, path)


def _fig_distances(result: Any, path: Path) -> Path:
    t = np.asarray(result.time, dtype=float)
    n = result.n_agents
    dist = result.pair_distances()
    pairs = list(combinations(range(n), 2))
    fig = new_figure(7.5, 4.9)
    ax = fig.add_subplot()
    many = len(pairs) > MAX_LEGEND_PAIRS
    colors = series_colors(len(pairs)) if not many else None
    for k, (i, j) in enumerate(pairs):
        if many:
            ax.plot(t, dist[:, i, j], color="0.6", lw=0.6, alpha=0.6)
        else:
            assert colors is not None
            ax.plot(
                t,
                dist[:, i, j],
                color=colors[k],
                lw=1.4,
                label=f"d{i + 1}{j + 1}" if n < 10 else f"d({i + 1},{j + 1})",
            )
    if many and pairs:
        iu, ju = np.triu_indices(n, k=1)
        ax.plot(t, dist[:, iu, ju].min(axis=1), color="k", lw=1.6, label="min over pairs")
        ax.plot([], [], color="0.6", lw=0.6, label=f"all {len(pairs)} pairs")
    r, big_r = float(result.safe_distance), float(result.detection_radius)
    ax.axhline(r, color="tab:red", ls="--", lw=1.2, label=f"r = {r:g} m (safe)")
    ax.axhline(big_r, color="tab:gray", ls="--", lw=1.2, label=f"R = {big_r:g} m (detection)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance [m]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    fig.suptitle(_title(result, "Relative distances", "distances"))
    handles, _ = ax.get_legend_handles_labels()
    legend_row(fig, handles, ncol=min(len(handles), 4))
    return _save(fig, path)


def _stacked(
    result: Any,
    path: Path,
    series: np.ndarray,
    labels: list[str],
    title: str,
    dashed: np.ndarray | None = None,
    dashed_label: str = "",
) -> Path:
    """One panel per component of ``series`` (T, n, k), one line per agent."""
    t = np.asarray(result.time, dtype=float)
    n, k = series.shape[1], series.shape[2]
    colors = series_colors(n)
    fig = new_figure(7.5, 1.5 + 2.0 * max(k, 1))
    axes = fig.subplots(max(k, 1), 1, sharex=True, squeeze=False)[:, 0]
    for c in range(k):
        ax = axes[c]
        for i in range(n):
            ax.plot(t, series[:, i, c], color=colors[i], lw=1.3)
            if dashed is not None:
                ax.plot(t, dashed[:, i, c], color=colors[i], lw=1.0, ls="--")
        ax.set_ylabel(labels[c])
        ax.grid(True, alpha=0.3)
    if k == 0:
        axes[0].text(0.5, 0.5, "no joints", ha="center", va="center", transform=axes[0].transAxes)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    if k:
        handles = agent_handles(n, colors, lw=1.3)
        if dashed is not None:
            handles.append(Line2D([], [], color="k", ls="--", lw=1.0, label=dashed_label))
        legend_row(fig, handles, ncol=min(len(handles), 6))
    return _save(fig, path)


def thrust_zoom(thrusts: np.ndarray) -> tuple[float, float] | None:
    """The y-limits of the thrust plot's zoomed panels, or None when no zoom is needed.

    The zoom spans the 5th to 95th percentile of every finite thrust, padded by a quarter
    of that width (at least 0.5 N): the hover level and the flight around it. It is
    drawn when the full range is more than :data:`ZOOM_RATIO` times that.
    """
    f = np.asarray(thrusts, dtype=float)
    f = f[np.isfinite(f)]
    if f.size == 0:
        return None
    lo, hi = (float(v) for v in np.percentile(f, ZOOM_PERCENTILES))
    pad = max(0.25 * (hi - lo), 0.5)
    lo, hi = lo - pad, hi + pad
    if float(f.max() - f.min()) <= ZOOM_RATIO * (hi - lo):
        return None
    return lo, hi


#: The rotors' colours in the thrust plot, F1 first (the '+' quadrotor's four as before).
ROTOR_COLORS = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)


def rotor_colors(n: int) -> list[Any]:
    """One colour per rotor of an ``n``-rotor robot, none repeated (then turbo past 10)."""
    return list(ROTOR_COLORS[:n]) if n <= len(ROTOR_COLORS) else series_colors(n)


def _fig_thrusts(result: Any, path: Path, title: str) -> Path:
    t = np.asarray(result.time, dtype=float)
    f = np.asarray(result.rotor_thrusts, dtype=float)
    n = min(f.shape[1], MAX_THRUST_PANELS)
    zoom = thrust_zoom(f[:, :n])
    ncols = 1 if n == 1 else 2 if n <= 4 else math.ceil(math.sqrt(n))
    nrows = math.ceil(n / ncols)
    rows = 2 * nrows if zoom else nrows
    heights = [1.0, 1.8] * nrows if zoom else [1.0] * nrows
    fig = new_figure(3.8 * ncols, 1.4 + (3.4 if zoom else 2.4) * nrows)
    grid = fig.add_gridspec(rows, ncols, height_ratios=heights)
    colors = rotor_colors(f.shape[2])
    full_axes: list[Any] = []
    zoom_axes: list[Any] = []
    first: Any = None
    for i in range(n):
        r, c = divmod(i, ncols)
        row = 2 * r if zoom else r
        ax = fig.add_subplot(grid[row, c], sharex=first, sharey=full_axes[0] if full_axes else None)
        first = first or ax
        full_axes.append(ax)
        panels = [ax]
        if zoom:
            zax = fig.add_subplot(
                grid[row + 1, c], sharex=first, sharey=zoom_axes[0] if zoom_axes else None
            )
            zoom_axes.append(zax)
            panels.append(zax)
            ax.axhspan(*zoom, color="0.85", zorder=0)  # where the zoom below looks
        for pax in panels:
            for m in range(f.shape[2]):
                pax.plot(t, f[:, i, m], color=colors[m], lw=1.1)
            pax.grid(True, alpha=0.3)
        ax.set_title(f"agent {i + 1}", fontsize="medium")
        if c == 0:
            ax.set_ylabel("thrust [N]")
            if zoom:
                panels[1].set_ylabel("zoom [N]")
        last = r == nrows - 1 or i + ncols >= n
        for pax in panels[:-1]:
            pax.tick_params(labelbottom=False)
        if last:
            panels[-1].set_xlabel("t [s]")
        else:
            panels[-1].tick_params(labelbottom=False)
        for pax in panels:
            if c > 0:
                pax.tick_params(labelleft=False)
            pax.yaxis.set_major_locator(MaxNLocator(4))
    if zoom is not None and zoom_axes:
        zoom_axes[0].set_ylim(*zoom)
    handles = [
        Line2D([], [], color=colors[m], lw=1.2, label=f"F{m + 1}") for m in range(f.shape[2])
    ]
    if zoom:
        lo_p, hi_p = ZOOM_PERCENTILES
        handles.append(
            Line2D(
                [], [], color="0.85", lw=6, label=f"zoom: {lo_p:g}th–{hi_p:g}th percentile, padded"
            )
        )
    more = f" (first {n} of {f.shape[1]} agents)" if f.shape[1] > n else ""
    fig.suptitle(title + more)
    legend_row(fig, handles, ncol=len(handles))
    return _save(fig, path)


# ----------------------------------------------------------------- 3-D snapshots
def robot_for(result: Any) -> Any:
    """The :class:`AerialManipulator` that a run's scenario names (default: the paper's)."""
    return robot_for_scenario(result.scenario)


def snapshot_3d(result: Any, k: int, path: Path, title: str, robot: Any = None) -> Path:
    """Every robot at logged sample ``k``: airframe with rotors, links, plate (Figs. 11-12)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    robot = robot if robot is not None else robot_for(result)
    q = np.asarray(result.q[k], dtype=float)
    n = q.shape[0]
    sk = skeleton(robot, q)  # shared with the animations (quadmanip.analysis.geometry)
    d = float(robot.spec.quadrotor.arm_length)
    rings = rotor_rings(sk, ROTOR_RADIUS_FRACTION * d, m=23)
    colors = series_colors(n)
    fig = new_figure(7.5, 5.6)
    ax = fig.add_subplot(projection="3d")
    pts = [sk.rotors.reshape(-1, 3), rings.reshape(-1, 3), sk.links.reshape(-1, 3)]
    for i in range(n):
        col = colors[i]
        for segment in sk.frame()[i]:  # the airframe (the '+': rotor 1 to 3 and 2 to 4)
            ax.plot(*segment.T, color="k", lw=2.0)
        for ring in rings[i]:
            ax.plot(*ring.T, color=col, lw=1.0)
        ax.scatter(*sk.centre[i], color=col, s=18)
        for j in range(sk.links.shape[1] - 1):
            ax.plot(*sk.links[i, j : j + 2].T, color=col, lw=4.0, solid_capstyle="round")
        if sk.plate is not None:
            poly = Poly3DCollection([sk.plate[i]], facecolor=col, edgecolor="k", alpha=0.45)
            ax.add_collection3d(poly)
    if sk.plate is not None:
        pts.append(sk.plate.reshape(-1, 3))
    allpts = np.concatenate(pts)
    if np.isfinite(allpts).all(axis=1).any():
        # The same metre on every axis, each axis spanning only what it needs.
        lo, hi = nice_bounds(allpts)
        half = (hi - lo) / 2.0
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(float(h) for h in half), zoom=0.95)
        # Fewer ticks on the short axes, so their labels do not run into each other.
        for axis, h in zip((ax.xaxis, ax.yaxis, ax.zaxis), half, strict=True):
            axis.set_major_locator(MaxNLocator(max(3, min(5, round(6 * h / half.max())))))
    ax.set_xlabel("x [m]", labelpad=10)
    ax.set_ylabel("y [m]", labelpad=10)
    ax.set_zlabel("z [m]", labelpad=8)
    fig.suptitle(title)
    handles = agent_handles(n, colors, lw=4.0)
    legend_row(fig, handles, ncol=min(len(handles), 6))
    return _save(fig, path, tight=True)


# ----------------------------------------------------------------- all of them
def figure_jobs(result: Any, out: Path) -> dict[str, Callable[[], Path]]:
    """The run's figures (:data:`FIGURES`), by content, each as a call that draws it into
    ``out`` and returns its path; in drawing order. A new figure is one entry here.

    The 3-D snapshots at the first and last sample are drawn for robots that carry a
    component (as the paper's Example 2); the pair distances need two agents.
    """
    t = np.asarray(result.time, dtype=float)
    if t.size == 0:
        return {}
    n = result.n_agents
    joints = np.asarray(result.joints, dtype=float)
    p = joints.shape[-1]
    jobs: dict[str, Callable[[], Path]] = {}
    jobs["trajectory"] = lambda: _fig_trajectory(result, out / FIGURES["trajectory"])
    if n >= 2:
        jobs["distances"] = lambda: _fig_distances(result, out / FIGURES["distances"])
        jobs["clearance"] = partial(clearance_figure, result, out / FIGURES["clearance"])
    if reference_at(result) is not None:  # a run with a [reference] (issue 14)
        title = _title(result, "Formation tracking", "tracking")
        jobs["tracking"] = partial(tracking_figure, result, out / FIGURES["tracking"], title)
    jobs["positions"] = lambda: _stacked(
        result,
        out / FIGURES["positions"],
        np.asarray(result.positions, dtype=float),
        ["x [m]", "y [m]", "z [m]"],
        _title(result, "Positions of the quadrotors", "positions"),
    )
    jobs["euler"] = lambda: _stacked(
        result,
        out / FIGURES["euler"],
        np.degrees(np.asarray(result.euler, dtype=float)),
        ["roll φ [deg]", "pitch θ [deg]", "yaw ψ [deg]"],
        _title(result, "Euler angles", "euler"),
    )
    jobs["joints"] = lambda: _stacked(
        result,
        out / FIGURES["joints"],
        joints,
        [f"α{j + 1} [rad]" for j in range(p)],
        _title(result, "Joint angles", "joints"),
        dashed=np.asarray(result.joint_targets, dtype=float).reshape(joints.shape),
        dashed_label="α_d (target)",
    )
    jobs["torques"] = lambda: _stacked(
        result,
        out / FIGURES["torques"],
        np.asarray(result.joint_torques, dtype=float).reshape(joints.shape),
        [f"u_α{j + 1} [N·m]" for j in range(p)],
        _title(result, "Joint torques", "torques"),
    )
    jobs["thrusts"] = lambda: _fig_thrusts(
        result, out / FIGURES["thrusts"], _title(result, "Rotor thrusts", "thrusts")
    )
    if _has_component(result):
        robot = robot_for(result)
        if robot.n_dof == np.asarray(result.q).shape[-1]:
            for content, k in (("start_3d", 0), ("end_3d", t.size - 1)):
                title = _title(result, f"The robots at t = {t[k]:g} s", content)
                path = out / FIGURES[content]
                jobs[content] = partial(snapshot_3d, result, k, path, title, robot)
    return jobs


def paper_figures(
    result: Any, out_dir: str | os.PathLike[str], workers: FigureWorkers | None = None
) -> list[Path]:
    """Draw the run's figures (:func:`figure_jobs`) into ``out_dir``; return the paths.

    With ``workers`` (:class:`~quadmanip.analysis.figure_workers.FigureWorkers`, started
    before the run) the figures are drawn in its processes, at once; else one by one here.
    The files are the same either way.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = figure_jobs(result, out)
    if workers is None or not workers.parallel or len(jobs) < 2:
        return [job() for job in jobs.values()]
    drawn = workers.draw(result, out, list(jobs))
    return [drawn[content] for content in jobs]
