"""The rows and the table of a sweep folder.

``DIR/runs/<run_id>.json`` holds one finished run (written atomically, so whole or absent);
``DIR/runs.parquet`` is rebuilt from the row files of the current sweep, in run order, with
a fixed column order and dtypes Parquet can hold.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.sim.monitor import DIVERGENCE_BOUND, TIME_SCALE_FLOOR, Monitor
from quadmanip.sweep.spec import SweepSpec

__all__ = [
    "FAILED_STATUSES",
    "ROWS_DIR",
    "STATUS_REASONS",
    "TABLE_NAME",
    "TRAJECTORIES_DIR",
    "build_table",
    "load_rows",
    "read_table",
    "row_path",
    "status_label",
    "trajectory_path",
    "write_table",
]

ROWS_DIR = "runs"
TABLE_NAME = "runs.parquet"
TRAJECTORIES_DIR = "trajectories"

#: Statuses a row can have besides the simulator's (completed, collision, flipped, …).
FAILED_STATUSES = ("invalid", "error")

#: Why a run ended, in physical words short enough for a heatmap cell (sweep-plot).
STATUS_REASONS = {
    "completed": "",
    "collision": "d ≤ r",  # two quadrotor centres within the safe distance
    # roll or pitch past the flip angle (Q singular at 90°, eq. 3)
    "flipped": f"tilt ≥ {math.degrees(Monitor.flip_angle):g}°",
    # the state left every bound, or is not finite
    "diverged": f"|x| > 1e{round(math.log10(DIVERGENCE_BOUND))}",
    # the closed loop's time scale far below any control period (quadmanip.sim.monitor)
    "unphysical": f"time scale < {TIME_SCALE_FLOOR * 1e6:g} µs",
    "stalled": "step budget",  # max_steps of the sweep's [execution]
    "timeout": "wall clock",  # run_timeout of the sweep's [execution]
    "interrupted": "by the user",
    "invalid": "rejected input",
    "error": "exception",
}


def status_label(status: str) -> str:
    """A status with its physical reason on a second line ("flipped\ntilt ≥ 85°")."""
    reason = STATUS_REASONS.get(status, "")
    return f"{status}\n{reason}" if reason else status


_META_HEAD = ["run_id", "index", "point", "repetition", "seed"]
_META_TAIL = ["warnings", "run_wall_time"]
_TEXT_COLUMNS = {"run_id", "status", "message", "warnings", "events"}


def row_path(out: Path, run_id: str) -> Path:
    return out / ROWS_DIR / f"{run_id}.json"


def trajectory_path(out: Path, run_id: str) -> Path:
    return out / TRAJECTORIES_DIR / f"{run_id}.nc"


def load_rows(spec: SweepSpec, out_dir: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """The finished rows of ``spec`` found in ``out_dir`` (run id → row)."""
    out = Path(out_dir)
    rows: dict[str, dict[str, Any]] = {}
    for run in spec.runs:
        path = row_path(out, run.run_id)
        try:
            row = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError):
            continue  # not finished (a row file is written atomically: whole or absent)
        if not isinstance(row, dict) or row.get("run_id") != run.run_id:
            continue
        if (
            spec.trajectories
            and row.get("status") not in FAILED_STATUSES
            and not trajectory_path(out, run.run_id).is_file()
        ):
            continue  # finished before trajectories were asked for: run it again
        rows[run.run_id] = row
    return rows


def _cell(value: Any) -> Any:
    if isinstance(value, list | tuple | dict):
        return json.dumps(value, separators=(",", ":"))
    return value


def build_table(spec: SweepSpec, rows: dict[str, dict[str, Any]]) -> Any:
    """A :class:`pandas.DataFrame` of ``rows`` in run order with a fixed column order.

    Columns: run_id, index, point, repetition, seed, the swept paths, status, message,
    the summary fields (in the summary's order), warnings, run_wall_time. Lists (events,
    warnings, vector-valued swept values) are JSON strings.
    """
    import pandas as pd

    ordered = [rows[r.run_id] for r in spec.runs if r.run_id in rows]
    params = spec.param_columns
    columns = [*_META_HEAD, *params, "status", "message"]
    fixed = set(columns) | set(_META_TAIL)
    for row in ordered:
        for key in row:
            if key not in fixed and key not in columns:
                columns.append(key)
    columns += _META_TAIL
    data = {c: _column(c, [_cell(row.get(c)) for row in ordered]) for c in columns}
    return pd.DataFrame(data, columns=columns)


def _column(name: str, values: list[Any]) -> Any:
    """One table column with a dtype Parquet can hold (nullable ints stay ints)."""
    import pandas as pd

    kinds = {type(v) for v in values if v is not None}
    if name in _TEXT_COLUMNS or kinds == {str}:
        return pd.array(values, dtype=object)
    if not kinds:
        return pd.array([math.nan] * len(values), dtype=float)  # e.g. no run settled
    if kinds == {bool}:
        return pd.array(values, dtype="boolean")
    if kinds == {int}:
        return pd.array(values, dtype="Int64")
    if kinds <= {int, float}:
        return pd.array([math.nan if v is None else float(v) for v in values], dtype=float)
    # Mixed types: Parquet wants one type per column, so write them as JSON text.
    return pd.array([None if v is None else json.dumps(v) for v in values], dtype=object)


def write_table(spec: SweepSpec, out: Path, rows: dict[str, dict[str, Any]]) -> Path:
    from quadmanip.io.results import atomic_output

    frame = build_table(spec, rows)
    path = out / TABLE_NAME
    with atomic_output(path) as tmp:
        frame.to_parquet(tmp, index=False)
    return path


def read_table(out_dir: str | os.PathLike[str]) -> Any:
    """The sweep table of ``out_dir`` as a DataFrame."""
    import pandas as pd

    path = Path(out_dir) / TABLE_NAME
    if not path.is_file():
        raise QuadmanipInputError(
            one_line(
                f"{Path(out_dir)}: no {TABLE_NAME} here; is it a sweep folder (quadmanip sweep "
                "... --out DIR)?"
            )
        )
    return pd.read_parquet(path)
