"""The paper's figures (Sec. 5, Figs. 4-17) for one run, as PNG files.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, never
through pyplot, so nothing is shown, no global backend is switched and no figure outlives
its function. Example 1's figure numbers (4-10) are used for runs without a component and
Example 2's (13-17, 11-12) for runs that carry one; the file names stay the same.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from quadmanip.analysis.geometry import (
    ROTOR_RADIUS_FRACTION,
    has_component,
    nice_bounds,
    robot_for_scenario,
    rotor_rings,
    scenario_get,
    skeleton,
)

DPI = 110
MAX_LEGEND_AGENTS = 12
MAX_LEGEND_PAIRS = 10
MAX_THRUST_PANELS = 16

FIGURE_NAMES = (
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

__all__ = ["DPI", "FIGURE_NAMES", "paper_figures", "robot_for", "snapshot_3d"]


# ----------------------------------------------------------------- helpers
_scenario_get = scenario_get  # the shared helpers live in quadmanip.analysis.geometry


def _has_component(result: Any) -> bool:
    return has_component(result.scenario)


def _colors(n: int) -> list[Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"] if n <= 10 else colormaps["turbo"]
    if n <= 10:
        return [cmap(i) for i in range(n)]
    return [cmap(x) for x in np.linspace(0.05, 0.95, n)]


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    """Save as PNG through a temporary file in the same folder, then os.replace."""
    from quadmanip.io.results import atomic_output

    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    fig.clear()
    return path


def _agent_legend(ax: Any, n: int, **kwargs: Any) -> None:
    if 0 < n <= MAX_LEGEND_AGENTS:
        ax.legend(fontsize="small", ncol=min(n, 4), **kwargs)


def _example(result: Any) -> tuple[str, Callable[[int, int], str]]:
    """("Example 1"/"Example 2", picker of the matching figure number)."""
    if _has_component(result):
        return "Example 2", lambda ex1, ex2: f"Fig. {ex2}"
    return "Example 1", lambda ex1, ex2: f"Fig. {ex1}"


def _title(result: Any, what: str, fig_no: str) -> str:
    name = _scenario_get(result.scenario, "name", default="")
    tail = f" — {name}" if name else ""
    return f"{what} (cf. paper {fig_no}){tail}"


# ----------------------------------------------------------------- 2-D figures
def _fig_trajectory(result: Any, path: Path) -> Path:
    p = np.asarray(result.positions, dtype=float)
    n = p.shape[1]
    colors = _colors(n)
    fig = _new_figure(6.4, 6.0)
    ax = fig.add_subplot()
    for i in range(n):
        ax.plot(p[:, i, 0], p[:, i, 1], color=colors[i], lw=1.5, label=f"agent {i + 1}")
        ax.plot(p[0, i, 0], p[0, i, 1], "s", color=colors[i], ms=8, mfc="none", mew=1.8)
        ax.plot(p[-1, i, 0], p[-1, i, 1], "o", color=colors[i], ms=8, mfc="none", mew=1.8)
    ax.plot([], [], "s", color="k", mfc="none", label="start")
    ax.plot([], [], "o", color="k", mfc="none", label="end")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_title(_title(result, "Planar trajectory", "Fig. 4"))
    if n <= MAX_LEGEND_AGENTS:
        ax.legend(fontsize="small", ncol=2)
    return _save(fig, path)


def _fig_distances(result: Any, path: Path) -> Path:
    t = np.asarray(result.time, dtype=float)
    n = result.n_agents
    dist = result.pair_distances()
    pairs = list(combinations(range(n), 2))
    fig = _new_figure(7.5, 4.5)
    ax = fig.add_subplot()
    many = len(pairs) > MAX_LEGEND_PAIRS
    colors = _colors(len(pairs)) if not many else None
    for k, (i, j) in enumerate(pairs):
        if many:
            ax.plot(t, dist[:, i, j], color="0.6", lw=0.6, alpha=0.6)
        else:
            assert colors is not None
            ax.plot(t, dist[:, i, j], color=colors[k], lw=1.4, label=f"d{i + 1}{j + 1}"
                    if n < 10 else f"d({i + 1},{j + 1})")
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
    ax.set_title(_title(result, "Relative distances", "Fig. 5"))
    ax.legend(fontsize="small", ncol=3)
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
    colors = _colors(n)
    fig = _new_figure(7.5, 1.2 + 2.0 * max(k, 1))
    axes = fig.subplots(max(k, 1), 1, sharex=True, squeeze=False)[:, 0]
    for c in range(k):
        ax = axes[c]
        for i in range(n):
            ax.plot(t, series[:, i, c], color=colors[i], lw=1.3, label=f"agent {i + 1}")
            if dashed is not None:
                ax.plot(t, dashed[:, i, c], color=colors[i], lw=1.0, ls="--")
        if dashed is not None:
            ax.plot([], [], color="k", ls="--", lw=1.0, label=dashed_label)
        ax.set_ylabel(labels[c])
        ax.grid(True, alpha=0.3)
    if k == 0:
        axes[0].text(0.5, 0.5, "no joints", ha="center", va="center",
                     transform=axes[0].transAxes)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title)
    if k:
        _agent_legend(axes[0], n, loc="best")
    return _save(fig, path)


def _fig_thrusts(result: Any, path: Path, title: str) -> Path:
    t = np.asarray(result.time, dtype=float)
    f = np.asarray(result.rotor_thrusts, dtype=float)
    n = min(f.shape[1], MAX_THRUST_PANELS)
    ncols = 1 if n == 1 else 2 if n <= 4 else math.ceil(math.sqrt(n))
    nrows = math.ceil(n / ncols)
    fig = _new_figure(3.8 * ncols, 1.2 + 2.4 * nrows)
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False).ravel()
    rotor_colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for i in range(n):
        ax = axes[i]
        for m in range(f.shape[2]):
            ax.plot(t, f[:, i, m], color=rotor_colors[m % 4], lw=1.2, label=f"F{m + 1}")
        ax.set_title(f"agent {i + 1}", fontsize="medium")
        ax.grid(True, alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    for ax in axes[:n]:
        if ax.get_subplotspec().is_last_row() or ax is axes[n - 1]:
            ax.set_xlabel("t [s]")
        if ax.get_subplotspec().is_first_col():
            ax.set_ylabel("thrust [N]")
    axes[0].legend(fontsize="small", ncol=2)
    more = f" (first {n} of {f.shape[1]} agents)" if f.shape[1] > n else ""
    fig.suptitle(title + more)
    return _save(fig, path)


# ----------------------------------------------------------------- 3-D snapshots
def robot_for(result: Any) -> Any:
    """The :class:`AerialManipulator` that a run's scenario names (default: the paper's)."""
    return robot_for_scenario(result.scenario)


def snapshot_3d(result: Any, k: int, path: Path, title: str, robot: Any = None) -> Path:
    """Every robot at logged sample ``k``: '+' frame with rotors, links, plate (Figs. 11-12)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    robot = robot if robot is not None else robot_for(result)
    q = np.asarray(result.q[k], dtype=float)
    n = q.shape[0]
    sk = skeleton(robot, q)  # shared with the animations (quadmanip.analysis.geometry)
    d = float(robot.spec.quadrotor.arm_length)
    rings = rotor_rings(sk, ROTOR_RADIUS_FRACTION * d, m=23)
    colors = _colors(n)
    fig = _new_figure(7.5, 6.5)
    ax = fig.add_subplot(projection="3d")
    pts = [sk.rotors.reshape(-1, 3), rings.reshape(-1, 3), sk.links.reshape(-1, 3)]
    for i in range(n):
        col = colors[i]
        for a, b in ((0, 2), (1, 3)):  # the '+' frame: rotor 1 to 3 and 2 to 4
            ax.plot(*np.stack([sk.rotors[i, a], sk.rotors[i, b]]).T, color="k", lw=2.0)
        for ring in rings[i]:
            ax.plot(*ring.T, color=col, lw=1.0)
        ax.scatter(*sk.centre[i], color=col, s=18, label=f"agent {i + 1}")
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
        ax.set_box_aspect(tuple(float(h) for h in half), zoom=0.88)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.set_xlabel("x [m]", labelpad=10)
    ax.set_ylabel("y [m]", labelpad=10)
    ax.set_zlabel("z [m]", labelpad=8)
    ax.set_title(title)
    _agent_legend(ax, n, loc="upper left")
    return _save(fig, path)


# ----------------------------------------------------------------- all of them
def paper_figures(result: Any, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Draw Figs. 4-10 (and 11-12 with a component) into ``out_dir``; return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = np.asarray(result.time, dtype=float)
    if t.size == 0:
        return []
    example, pick = _example(result)
    n = result.n_agents
    paths = [
        _fig_trajectory(result, out / FIGURE_NAMES[0]),
    ]
    if n >= 2:
        paths.append(_fig_distances(result, out / FIGURE_NAMES[1]))
    paths.append(_stacked(
        result, out / FIGURE_NAMES[2], np.asarray(result.positions, dtype=float),
        ["x [m]", "y [m]", "z [m]"],
        _title(result, f"Positions of the quadrotors, {example}", pick(6, 13)),
    ))
    paths.append(_stacked(
        result, out / FIGURE_NAMES[3], np.degrees(np.asarray(result.euler, dtype=float)),
        ["roll φ [deg]", "pitch θ [deg]", "yaw ψ [deg]"],
        _title(result, f"Euler angles, {example}", pick(7, 14)),
    ))
    joints = np.asarray(result.joints, dtype=float)
    p = joints.shape[-1]
    paths.append(_stacked(
        result, out / FIGURE_NAMES[4], joints, [f"α{j + 1} [rad]" for j in range(p)],
        _title(result, f"Joint angles, {example}", pick(8, 15)),
        dashed=np.asarray(result.joint_targets, dtype=float).reshape(joints.shape),
        dashed_label="α_d",
    ))
    paths.append(_stacked(
        result, out / FIGURE_NAMES[5],
        np.asarray(result.joint_torques, dtype=float).reshape(joints.shape),
        [f"u_α{j + 1} [N·m]" for j in range(p)],
        _title(result, f"Joint torques, {example}", pick(9, 16)),
    ))
    paths.append(_fig_thrusts(
        result, out / FIGURE_NAMES[6],
        _title(result, f"Rotor thrusts, {example}", pick(10, 17)),
    ))
    if _has_component(result):
        robot = robot_for(result)
        if robot.n_dof == np.asarray(result.q).shape[-1]:
            paths.append(snapshot_3d(
                result, 0, out / FIGURE_NAMES[7],
                _title(result, f"The robots at t = {t[0]:g} s", "Fig. 11"), robot))
            paths.append(snapshot_3d(
                result, t.size - 1, out / FIGURE_NAMES[8],
                _title(result, f"The robots at t = {t[-1]:g} s", "Fig. 12"), robot))
    return paths
