"""``quadmanip sweep-plot``: a metric of a sweep's table over one or two swept fields.

With ``x`` and ``y`` the figure is a heatmap (one cell per pair of values); with ``x`` only
it is a line plot, one line per combination of the other swept fields. Repetitions, and
any swept field that is neither x, y nor a line, are averaged (mean of the runs whose
metric is defined). Cells and points where runs did not complete say how they ended.

The metric ``status`` is categorical: each cell shows the most common status of its runs
(and the fraction that completed); in a line plot it is the fraction of completed runs.
A heatmap cell whose runs did not complete names the physical reason under the status
(``table.STATUS_REASONS``: "flipped" / "tilt ≥ 85°", "unphysical" / "time scale < 10 µs", …).
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError
from quadmanip.io.results import check_out_file
from quadmanip.sweep.folder import MANIFEST_NAME
from quadmanip.sweep.spec import RESERVED_COLUMNS
from quadmanip.sweep.table import STATUS_REASONS, read_table, status_label

__all__ = ["STATUS_COLOURS", "sweep_plot"]

STATUS_COLOURS = {
    "completed": "#2e7d32",
    "collision": "#c62828",
    "flipped": "#ef6c00",
    "diverged": "#6a1b9a",
    "unphysical": "#ad1457",
    "interrupted": "#1565c0",
    "stalled": "#795548",
    "timeout": "#8d6e63",
    "invalid": "#9e9e9e",
    "error": "#212121",
}
_META = set(RESERVED_COLUMNS)


def _legend_label(status: str) -> str:
    reason = STATUS_REASONS.get(status, "")
    return f"{status}: {reason}" if reason else status


def _swept_groups(out: Path, frame: Any) -> list[list[str]]:
    """The swept columns, grouped by what varies together (``also`` and ``zip``)."""
    try:
        manifest = json.loads((out / MANIFEST_NAME).read_text("utf-8"))
        groups: dict[str, list[str]] = {}
        for k, axis in enumerate(manifest["axes"]):
            key = f"zip:{axis['zip']}" if axis.get("zip") else f"axis:{k}"
            cols = [axis["path"], *axis.get("also", [])]
            groups.setdefault(key, []).extend(c for c in cols if c in frame.columns)
        return [g for g in groups.values() if g]
    except (OSError, ValueError, KeyError, TypeError):
        return [[c] for c in frame.columns if "." in c]


def _resolve(
    frame: Any, name: str, what: str, preferred: Sequence[str], linked: Sequence[Sequence[str]] = ()
) -> str:
    """A column by exact name, or by a unique dotted suffix ("weight" → "graph.weight").

    Swept fields (``preferred``) win: ``safe_distance`` is avoidance.safe_distance when
    that is swept, not the summary's column of the same name.
    """
    if name in preferred:
        return name
    pool = list(preferred) or [c for c in frame.columns if c not in _META]
    hits = [c for c in pool if c.endswith("." + name)]
    if len(hits) > 1 and linked:  # e.g. graph.weight and its also = velocity_graph.weight
        heads = {g[0] for g in linked if set(hits) <= set(g)}
        hits = [h for h in hits if h in heads] or hits
    if len(hits) == 1:
        return hits[0]
    if name in frame.columns:
        return name
    if len(hits) > 1:
        raise QuadmanipInputError(
            f"--{what} {name}: matches {', '.join(hits)}; give the full dotted path"
        )
    import difflib

    close = difflib.get_close_matches(name, list(frame.columns), n=1, cutoff=0.5)
    hint = (
        f"did you mean '{close[0]}'?"
        if close
        else ("swept fields: " + ", ".join(preferred) if preferred else "no swept fields")
    )
    raise QuadmanipInputError(f"--{what} {name}: not a column of the sweep table; {hint}")


def _where(
    frame: Any, items: Sequence[str], swept: Sequence[str], groups: Sequence[Sequence[str]] = ()
) -> Any:
    import tomllib

    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise QuadmanipInputError(
                f"--where {item!r}: expected FIELD=VALUE, e.g. --where avoidance.safe_distance=2"
            )
        col = _resolve(frame, key.strip(), "where", swept, groups)
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        if isinstance(value, int | float) and not isinstance(value, bool):
            numeric = frame[col].astype(float)
            mask = np.isclose(numeric, float(value), rtol=1e-9, atol=1e-12)
        else:
            mask = frame[col] == value
        if not mask.any():
            values = ", ".join(_label(v) for v in _ordered(frame[col].unique()))
            raise QuadmanipInputError(
                f"--where {item}: no run has {col} = {text.strip()}; its values are {values}"
            )
        frame = frame[mask]
    return frame


def _ordered(values: Any) -> list[Any]:
    vals = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    try:
        return sorted(vals)
    except TypeError:
        return sorted(vals, key=str)


def _label(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _numeric(frame: Any, metric: str) -> Any:
    import pandas as pd

    col = frame[metric]
    if col.dtype == bool:
        return col.astype(float)
    values = pd.to_numeric(col, errors="coerce")
    if values.isna().all() and col.notna().any():
        raise QuadmanipInputError(
            f"--metric {metric}: not a numeric column (e.g. {col.dropna().iloc[0]!r}); use a "
            "number such as formation_time, min_pair_distance or max_tilt_deg, or status"
        )
    return values.astype(float)


def _failure_note(statuses: Sequence[str]) -> str:
    """'' when every run completed, else e.g. 'collision' or '2/3 flipped'."""
    bad = Counter(s for s in statuses if s != "completed")
    if not bad:
        return ""
    status, k = bad.most_common(1)[0]
    return status if k == len(statuses) else f"{k}/{len(statuses)} {status}"


def _axis_label(metric: str) -> str:
    units = {"_time": "s", "_distance": "m", "_deg": "deg", "_drift": "m"}
    for suffix, unit in units.items():
        if metric.endswith(suffix) or metric.endswith(suffix + "_final"):
            return f"{metric} [{unit}]"
    if metric.startswith("rotor_thrust"):
        return f"{metric} [N]"
    return metric


def _save(fig: Any, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from quadmanip.io.results import atomic_output

    FigureCanvasAgg(fig)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=150, format="png")
    return path


def _heatmap(frame: Any, x: str, y: str, metric: str, title: str) -> Any:
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    xs, ys = _ordered(frame[x].unique()), _ordered(frame[y].unique())
    grid = np.full((len(ys), len(xs)), np.nan)
    notes = [["" for _ in xs] for _ in ys]
    runs = np.zeros((len(ys), len(xs)), dtype=int)
    status_cells = [["" for _ in xs] for _ in ys]
    values = None if metric == "status" else _numeric(frame, metric)
    for (xv, yv), group in frame.groupby([x, y], sort=False):
        i, j = ys.index(yv), xs.index(xv)
        statuses = [str(s) for s in group["status"]]
        runs[i, j] = len(statuses)
        notes[i][j] = _failure_note(statuses)
        status_cells[i][j] = Counter(statuses).most_common(1)[0][0]
        if values is not None:
            v = values.loc[group.index]
            grid[i, j] = float(v.mean()) if v.notna().any() else np.nan

    fig = Figure(figsize=(1.3 * len(xs) + 3.2, 0.8 * len(ys) + 2.4), layout="constrained")
    ax = fig.add_subplot()
    if metric == "status":
        names = [s for s in STATUS_COLOURS if any(s in row for row in status_cells)]
        names += sorted({s for row in status_cells for s in row if s and s not in names})
        status_cmap = ListedColormap([STATUS_COLOURS.get(s, "#607d8b") for s in names])
        codes = np.array(
            [[names.index(s) if s else np.nan for s in row] for row in status_cells], dtype=float
        )
        ax.imshow(
            codes, cmap=status_cmap, vmin=-0.5, vmax=len(names) - 0.5, origin="lower", aspect="auto"
        )
        for i in range(len(ys)):
            for j in range(len(xs)):
                if runs[i, j] == 0:
                    continue
                statuses = frame[(frame[x] == xs[j]) & (frame[y] == ys[i])]["status"]
                done = int((statuses == "completed").sum())
                text = status_label(status_cells[i][j])
                text += f"\n{done}/{runs[i, j]}" if runs[i, j] > 1 else ""
                ax.text(j, i, text, ha="center", va="center", color="white", fontsize=8)
        ax.legend(
            handles=[
                Patch(color=STATUS_COLOURS.get(s, "#607d8b"), label=_legend_label(s)) for s in names
            ],
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=8,
            frameon=False,
        )
    else:
        cmap = colormaps["viridis"].with_extremes(bad="#d9d9d9")
        finite = grid[np.isfinite(grid)]
        image = ax.imshow(
            np.ma.masked_invalid(grid),
            cmap=cmap,
            origin="lower",
            aspect="auto",
            vmin=finite.min() if finite.size else None,
            vmax=finite.max() if finite.size else None,
        )
        bar = fig.colorbar(image, ax=ax)
        bar.set_label(_axis_label(metric))
        missing = "not reached" if metric.endswith("_time") else "n/a"
        failed: set[str] = set()
        unreached = False
        for i in range(len(ys)):
            for j in range(len(xs)):
                if runs[i, j] == 0:
                    continue
                value = grid[i, j]
                lines = [] if not math.isfinite(value) else [f"{value:.3g}"]
                worst = notes[i][j].split()[-1] if notes[i][j] else ""
                if notes[i][j]:
                    lines.append(notes[i][j])
                    if STATUS_REASONS.get(worst):
                        lines.append(STATUS_REASONS[worst])
                if not math.isfinite(value):
                    if worst:  # a cell without a value, coloured by how its runs ended
                        failed.add(worst)
                        ax.add_patch(
                            Rectangle(
                                (j - 0.5, i - 0.5),
                                1,
                                1,
                                alpha=0.45,
                                color=STATUS_COLOURS.get(worst, "#607d8b"),
                            )
                        )
                    else:
                        lines.append(missing)
                        unreached = True
                dark = False
                if math.isfinite(value):  # white text on the dark end of the colour map
                    r, g, b, _ = cmap(image.norm(value))
                    dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5
                ax.text(
                    j,
                    i,
                    "\n".join(lines),
                    ha="center",
                    va="center",
                    fontsize=8,
                    color="white" if dark else "black",
                )
        handles = [
            Patch(color=STATUS_COLOURS.get(s, "#607d8b"), alpha=0.45, label=_legend_label(s))
            for s in [*STATUS_COLOURS, *sorted(failed)]
            if s in failed
        ]
        handles = list({h.get_label(): h for h in handles}.values())
        if unreached:
            handles.append(Patch(color="#d9d9d9", label=f"completed, {missing}"))
        if handles:
            ax.legend(
                handles=handles,
                loc="upper left",
                bbox_to_anchor=(0.0, -0.12),
                ncols=len(handles),
                fontsize=8,
                frameon=False,
            )
    ax.set_xticks(range(len(xs)), [_label(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_label(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    per_cell = sorted({int(n) for n in runs.flat if n})
    runs_text = "/".join(str(n) for n in per_cell)
    ax.set_title(
        f"{title}\n{'' if metric == 'status' else 'mean '}{metric} over "
        f"{runs_text} run{'s' if per_cell != [1] else ''} per cell",
        fontsize=10,
    )
    return fig


def _lines(frame: Any, x: str, metric: str, others: Sequence[str], title: str) -> Any:
    from matplotlib.figure import Figure

    xs = _ordered(frame[x].unique())
    numeric_x = all(isinstance(v, int | float) and not isinstance(v, bool) for v in xs)
    pos = {v: (float(v) if numeric_x else k) for k, v in enumerate(xs)}
    values = (
        (frame["status"] == "completed").astype(float)
        if metric == "status"
        else _numeric(frame, metric)
    )
    varying = [c for c in others if frame[c].nunique(dropna=False) > 1]
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    groups = frame.groupby(varying, sort=True) if varying else [((), frame)]
    missing: dict[float, list[tuple[Any, str]]] = {}
    for key, group in groups:
        key = key if isinstance(key, tuple) else (key,)
        label = ", ".join(f"{c} = {_label(v)}" for c, v in zip(varying, key, strict=True))
        px, mean, lo, hi, notes = [], [], [], [], []
        for xv in xs:
            sel = group[group[x] == xv]
            if sel.empty:
                continue
            v = values.loc[sel.index]
            px.append(pos[xv])
            mean.append(float(v.mean()) if v.notna().any() else np.nan)
            lo.append(float(v.min()) if v.notna().any() else np.nan)
            hi.append(float(v.max()) if v.notna().any() else np.nan)
            notes.append(_failure_note([str(s) for s in sel["status"]]))
        (line,) = ax.plot(px, mean, marker="o", label=label or None)
        if len(group) > len(px):  # repetitions: show their spread
            ax.fill_between(px, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
        if metric != "status":
            for xp, m, note in zip(px, mean, notes, strict=True):
                if math.isfinite(m):
                    if note:  # some repetitions failed
                        ax.annotate(
                            note,
                            (xp, m),
                            fontsize=7,
                            xytext=(3, 4),
                            textcoords="offset points",
                            color=STATUS_COLOURS.get(note.split()[-1], "black"),
                        )
                    continue
                # No value: a cross on the bottom edge (below), with how the runs ended.
                missing.setdefault(xp, []).append(
                    (
                        line.get_color(),
                        note or ("not reached" if metric.endswith("_time") else "no value"),
                    )
                )
    if not numeric_x:
        ax.set_xticks(list(pos.values()), [_label(v) for v in xs])
    ax.set_xlabel(x)
    ax.set_ylabel("fraction completed" if metric == "status" else _axis_label(metric))
    ax.grid(True, alpha=0.3)
    if varying:
        ax.legend(fontsize=8)
    for xp, marks in missing.items():
        for k, (colour, note) in enumerate(marks):
            y = 0.03 + 0.045 * k
            ax.plot(
                [xp],
                [y],
                marker="x",
                color=colour,
                clip_on=False,
                transform=ax.get_xaxis_transform(),
            )
            ax.annotate(
                note,
                (xp, y),
                xycoords=ax.get_xaxis_transform(),
                fontsize=6,
                xytext=(4, -2),
                textcoords="offset points",
                color=STATUS_COLOURS.get(note.split()[-1], "#555555"),
            )
    if missing:
        title += "\n× on the bottom edge: no value (the run failed, or never got there)"
    ax.set_title(title, fontsize=10)
    return fig


def sweep_plot(
    out_dir: str | os.PathLike[str],
    x: str,
    y: str | None = None,
    metric: str = "formation_time",
    out: str | os.PathLike[str] | None = None,
    where: Sequence[str] = (),
) -> Path:
    """Draw ``metric`` over ``x`` (and ``y``) from ``out_dir/runs.parquet``; return the PNG."""
    folder = Path(out_dir)
    frame = read_table(folder)
    if frame.empty:
        raise QuadmanipInputError(f"{folder}: the sweep table has no rows yet; run the sweep")
    groups = _swept_groups(folder, frame)
    swept = [c for g in groups for c in g]
    x_col = _resolve(frame, x, "x", swept, groups)
    y_col = _resolve(frame, y, "y", swept, groups) if y else None
    if y_col == x_col:
        raise QuadmanipInputError(f"--y {y}: is the same field as --x; pick another")
    metric_col = "status" if metric == "status" else _resolve(frame, metric, "metric", [])
    frame = _where(frame, where, swept, groups)
    for col in (x_col, y_col):
        if col is not None and frame[col].isna().all():
            raise QuadmanipInputError(f"{col}: has no values in the table")
    name = folder.name
    with_manifest = folder / MANIFEST_NAME
    if with_manifest.is_file():
        try:
            name = json.loads(with_manifest.read_text("utf-8")).get("name", name)
        except ValueError:
            pass
    title = name + (f" ({', '.join(where)})" if where else "")
    target = Path(out) if out is not None else folder / f"sweep_{metric_col}.png"
    check_out_file(target)  # before drawing: a folder, or a path under a file, is refused
    if y_col is not None:
        fig = _heatmap(frame, x_col, y_col, metric_col, title)
    else:
        others = [g[0] for g in groups if x_col not in g]
        fig = _lines(frame, x_col, metric_col, others, title)
    return _save(fig, target)
