"""Run a sweep on Dask distributed, one task per run, resumable from its row files.

Layout of the output folder ``DIR``::

    sweep.json              what was swept (manifest; rewritten on every start)
    sweep.toml              a copy of the sweep file
    runs/<run_id>.json      one row per finished run, written atomically as it finishes
    runs.parquet            the table: every row file of this sweep, in run order
    trajectories/<id>.nc    per-run trajectories, only with [output] trajectories = true

A run's row file appears only after its trajectories (if asked for), so a row file means
"this run is done". On start, runs whose row file exists are skipped; the table is rebuilt
from the row files after each batch of completions and at the end, so a sweep killed at
any moment and started again finishes with the same table as one that was never stopped.

Tasks go to an embedded :class:`distributed.LocalCluster` (one single-threaded worker
process per core, at most one per pending run) or, with a scheduler address, to an existing
Dask cluster. The client machine writes every file, so remote workers need no shared disk.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import secrets
import sys
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError
from quadmanip.sweep.spec import RunSpec, SweepSpec

__all__ = [
    "MANIFEST_NAME",
    "ROWS_DIR",
    "TABLE_NAME",
    "TRAJECTORIES_DIR",
    "RunTask",
    "SweepOutcome",
    "build_table",
    "load_rows",
    "read_table",
    "run_one",
    "run_sweep",
]

ROWS_DIR = "runs"
TABLE_NAME = "runs.parquet"
MANIFEST_NAME = "sweep.json"
SWEEP_COPY_NAME = "sweep.toml"
TRAJECTORIES_DIR = "trajectories"
LOCK_NAME = ".sweep.lock"
TABLE_INTERVAL_S = 2.0  # at most one table rebuild per this many seconds (and one at the end)

#: Statuses a row can have besides the simulator's (completed, collision, flipped, …).
FAILED_STATUSES = ("invalid", "error")

_META_HEAD = ["run_id", "index", "point", "repetition", "seed"]
_META_TAIL = ["warnings", "run_wall_time"]
_TEXT_COLUMNS = {"run_id", "status", "message", "warnings", "events"}


# ----------------------------------------------------------------- worker side
@dataclass(frozen=True)
class RunTask:
    """One run as shipped to a worker: the run and how to get its base scenario."""

    run: RunSpec
    base_kind: str  # "builtin" | "file"
    base_ref: str  # built-in name or the file path on the submitting machine
    base_text: str
    strict: bool = False
    trajectories: bool = False
    timeout: float | None = None  # wall-clock seconds before the run is stopped
    max_steps: int | None = None  # solver steps (progress calls) before it is "stalled"


def _base_row(run: RunSpec) -> dict[str, Any]:
    row: dict[str, Any] = {
        "run_id": run.run_id, "index": run.index, "point": run.point,
        "repetition": run.repetition, "seed": run.seed,
    }
    row.update(run.params)
    return row


def _base_source(task: RunTask) -> str:
    """What load_scenario should read: the built-in name, the file, or a local copy of it."""
    if task.base_kind == "builtin":
        return task.base_ref
    path = Path(task.base_ref)
    with contextlib.suppress(OSError, UnicodeDecodeError):
        if path.is_file() and path.read_text("utf-8") == task.base_text:
            return str(path)
    # A worker on another machine: a private copy under the same file name.
    digest = hashlib.sha256(task.base_text.encode()).hexdigest()[:16]
    copy = Path(tempfile.gettempdir()) / f"quadmanip-sweep-{digest}" / path.name
    if not copy.is_file():
        from quadmanip.io.results import atomic_write_text

        atomic_write_text(copy, task.base_text)
    return str(copy)


def _load(task: RunTask) -> Any:
    import numpy as np

    from quadmanip.scenario import load_scenario

    run = task.run
    source = _base_source(task)
    overrides: dict[str, Any] = dict(run.overrides)
    overrides.setdefault("seed", run.seed)
    scenario = load_scenario(source, overrides=overrides, strict=task.strict)
    sigma = np.asarray(run.position_jitter, dtype=float)
    if np.any(sigma > 0):
        rng = np.random.default_rng(run.seed)
        start = np.array([a.position for a in scenario.agents], dtype=float)
        moved = start + rng.standard_normal(start.shape) * sigma
        for i, position in enumerate(moved):
            overrides[f"agents.{i}.position"] = position.tolist()
        scenario = load_scenario(source, overrides=overrides, strict=task.strict)
    return scenario


def _message(result: Any) -> str:
    """One line on why a run stopped early ("" for a completed run)."""
    if result.status == "completed":
        return ""
    event = next((e for e in result.events if e.kind == result.status), None)
    if event is None and result.events:
        event = result.events[0]
    if event is None:
        return result.status
    text = event.message or event.kind
    agents = f" (agents {', '.join(str(a) for a in event.agents)})" if event.agents else ""
    return f"{text} at t = {event.time:.4g} s{agents}".replace("\n", " ")


def _netcdf_bytes(result: Any) -> bytes:
    from quadmanip.io.results import netcdf_engine, to_dataset

    with tempfile.TemporaryDirectory(prefix="quadmanip-sweep-") as tmp:
        path = Path(tmp) / "trajectories.nc"
        to_dataset(result).to_netcdf(path, engine=netcdf_engine())
        return path.read_bytes()


class RunTimeout(Exception):
    """Raised from the progress callback when a run exceeds its wall-clock budget."""


class RunStalled(Exception):
    """Raised from the progress callback when a run exceeds its step budget."""


def run_one(task: RunTask) -> dict[str, Any]:
    """Run one sweep point on a worker; never raises for a bad run.

    Returns ``{"row": {...}, "trajectories": bytes | None}``. The row holds the run's
    identity and swept values, ``status`` (the simulator's; "invalid" for a scenario the
    loader rejects; "stalled" past ``max_steps``; "timeout" past ``run_timeout``; "error"
    for an exception),
    ``message``, every summary field, the warnings raised, and ``run_wall_time`` (load +
    simulate, s).
    """
    start = time.perf_counter()
    row = _base_row(task.run)
    row.update(status="error", message="")
    trajectories = None
    seen: set[str] = set()
    state: dict[str, Any] = {"t": 0.0, "steps": 0, "stopped": None}

    def progress(t: float) -> None:  # called once per accepted solver step / control sample
        state["t"] = t
        state["steps"] += 1
        if task.max_steps is not None and state["steps"] > task.max_steps:
            state["stopped"] = "stalled"
            raise RunStalled(f"max_steps = {task.max_steps}")
        if task.timeout is not None and time.perf_counter() - start > task.timeout:
            state["stopped"] = "timeout"
            raise RunTimeout(f"run_timeout = {task.timeout:g} s")

    def keep(message: Any, *args: Any, **kwargs: Any) -> None:
        if len(seen) < 50:
            seen.add(str(message).replace("\n", " "))

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")  # the same warnings in every row, whatever ran before
            warnings.showwarning = keep
            from quadmanip.sim import simulate

            scenario = _load(task)
            result = simulate(scenario, progress=progress)
            summary = result.summary()
            if task.trajectories:
                trajectories = _netcdf_bytes(result)
        row["status"] = str(summary.pop("status"))
        row["message"] = _message(result)
        row.update(summary)
    except QuadmanipInputError as exc:
        row.update(status="invalid", message=str(exc).replace("\n", " "))
    except Exception as exc:  # a crashed run is a row, not a crashed sweep
        text = str(exc).replace("\n", " ")
        row.update(status="error", message=f"{type(exc).__name__}: {text}"[:2000])
    if state["stopped"] == "timeout":
        row.update(status="timeout", message=(
            f"stopped by run_timeout = {task.timeout:g} s of wall time at t = "
            f"{float(state['t']):.4g} s simulated"))
    elif state["stopped"] == "stalled":
        row.update(status="stalled", message=(
            f"stopped after max_steps = {task.max_steps} solver steps at t = "
            f"{float(state['t']):.4g} s simulated"))
    row["warnings"] = sorted(seen)
    row["run_wall_time"] = time.perf_counter() - start
    return {"row": row, "trajectories": trajectories}


# ----------------------------------------------------------------- rows and table
def _row_path(out: Path, run_id: str) -> Path:
    return out / ROWS_DIR / f"{run_id}.json"


def _trajectory_path(out: Path, run_id: str) -> Path:
    return out / TRAJECTORIES_DIR / f"{run_id}.nc"


def load_rows(spec: SweepSpec, out_dir: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """The finished rows of ``spec`` found in ``out_dir`` (run id → row)."""
    out = Path(out_dir)
    rows: dict[str, dict[str, Any]] = {}
    for run in spec.runs:
        path = _row_path(out, run.run_id)
        try:
            row = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError):
            continue  # not finished (a row file is written atomically: whole or absent)
        if not isinstance(row, dict) or row.get("run_id") != run.run_id:
            continue
        if (
            spec.trajectories
            and row.get("status") not in FAILED_STATUSES
            and not _trajectory_path(out, run.run_id).is_file()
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


def _write_table(spec: SweepSpec, out: Path, rows: dict[str, dict[str, Any]]) -> Path:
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
            f"{Path(out_dir)}: no {TABLE_NAME} here; is it a sweep folder (quadmanip sweep "
            "... --out DIR)?"
        )
    return pd.read_parquet(path)


# ----------------------------------------------------------------- the folder
@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """One sweep process per folder at a time (the lock dies with the process)."""
    import fcntl

    handle = open(out / LOCK_NAME, "a+")  # noqa: SIM115 - held for the whole block
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise QuadmanipInputError(
                f"{out}: another `quadmanip sweep` is writing to this folder; wait for it or "
                "choose another --out"
            ) from None
        yield
    finally:
        handle.close()


def _prepare(spec: SweepSpec, out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise QuadmanipInputError(f"{out}: is a file, not a folder; choose another --out")
    (out / ROWS_DIR).mkdir(parents=True, exist_ok=True)


def _write_manifest(spec: SweepSpec, out: Path) -> None:
    from quadmanip.io.results import atomic_write_text

    for folder in (out, out / ROWS_DIR, out / TRAJECTORIES_DIR):  # left by a killed sweep
        for stale in folder.glob(".*.tmp.*"):
            with contextlib.suppress(OSError):
                stale.unlink()
    atomic_write_text(out / MANIFEST_NAME, json.dumps(spec.manifest(), indent=2) + "\n")
    if spec.text:
        atomic_write_text(out / SWEEP_COPY_NAME, spec.text)


# ----------------------------------------------------------------- the client
@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did."""

    out_dir: Path
    table: Path
    total: int
    skipped: int  # finished in an earlier start
    ran: int  # finished in this start
    counts: dict[str, int] = field(default_factory=dict)  # status → rows, whole table
    lost: int = 0  # runs without a row because the cluster went away
    interrupted: bool = False

    @property
    def finished(self) -> int:
        return sum(self.counts.values())


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _client(spec: SweepSpec, scheduler: str | None, workers: int | None,
            pending: int) -> Iterator[Any]:
    from distributed import Client, LocalCluster

    address = scheduler or spec.scheduler
    if address:
        try:
            client = Client(address, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise QuadmanipInputError(
                f"--scheduler {address}: cannot reach a Dask scheduler there ({exc}); start "
                "one with `dask scheduler` and workers with `dask worker tcp://HOST:8786`"
            ) from None
        try:
            with contextlib.suppress(Exception):
                if not client.scheduler_info().get("workers"):
                    print(f"quadmanip: the scheduler at {address} has no workers yet; the runs "
                          f"start when one joins (dask worker {address} --nthreads 1)",
                          file=sys.stderr)
            yield client
        finally:
            client.close()
        return
    n = max(1, min(workers or spec.workers or _cores(), pending))
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
        # No dashboard unless asked for; ":0" keeps the scheduler's HTTP endpoints off 8787.
        dashboard_address=spec.dashboard or ":0",
        scheduler_kwargs={} if spec.dashboard else {"dashboard": False},
    )
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _is_lost(exc: BaseException) -> bool:
    """A future that failed because of the cluster, not because of its run."""
    from distributed.client import FutureCancelledError

    names = {type(exc).__name__}
    return isinstance(exc, FutureCancelledError | OSError | TimeoutError) or bool(
        names & {"CancelledError", "CommClosedError"}
    )


def run_sweep(
    spec: SweepSpec,
    out_dir: str | os.PathLike[str],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    client: Any | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> SweepOutcome:
    """Run every unfinished run of ``spec`` and write ``out_dir`` (see the module doc).

    ``client``: an existing :class:`distributed.Client` to use (it is left open); else
    ``scheduler`` (or the sweep's ``[execution] scheduler``) names a cluster to connect to,
    else a LocalCluster of ``workers`` processes (default: one per core) is started.
    A KeyboardInterrupt (Ctrl-C, or SIGTERM turned into one by the command line) cancels
    what is running, writes the table of what finished and re-raises.
    """
    out = Path(out_dir)
    _prepare(spec, out)
    with _locked(out):
        _write_manifest(spec, out)
        rows = load_rows(spec, out)
        skipped = len(rows)
        pending = [r for r in spec.runs if r.run_id not in rows]
        outcome = SweepOutcome(out_dir=out, table=out / TABLE_NAME, total=len(spec.runs),
                               skipped=skipped, ran=0)
        try:
            if pending:
                _execute(spec, out, pending, rows, outcome, scheduler, workers, progress,
                         client, on_row)
        except KeyboardInterrupt:
            outcome.interrupted = True
            raise
        finally:
            _write_table(spec, out, rows)
            outcome.counts = dict(Counter(str(r.get("status")) for r in rows.values()))
    return outcome


def _execute(
    spec: SweepSpec, out: Path, pending: list[RunSpec], rows: dict[str, dict[str, Any]],
    outcome: SweepOutcome, scheduler: str | None, workers: int | None, progress: bool,
    client: Any | None, on_row: Callable[[dict[str, Any]], None] | None,
) -> None:
    from distributed import as_completed
    from tqdm import tqdm

    from quadmanip.io.results import atomic_write_bytes, atomic_write_text

    bar = tqdm(total=len(spec.runs), initial=len(rows), unit="run", disable=not progress,
               dynamic_ncols=True, file=sys.stderr, desc=spec.name)
    statuses = Counter(str(r.get("status")) for r in rows.values())
    bar.set_postfix_str(_counts_text(statuses), refresh=False)
    owned = contextlib.nullcontext(client) if client is not None else _client(
        spec, scheduler, workers, len(pending))
    try:
        with owned as dask_client:
            token = secrets.token_hex(4)
            by_key: dict[str, tuple[RunSpec, Any]] = {}
            futures = []
            for run in pending:
                task = RunTask(run=run, base_kind=spec.base_kind, base_ref=spec.base_ref,
                               base_text=spec.base_text, strict=spec.strict,
                               trajectories=spec.trajectories, timeout=spec.run_timeout,
                               max_steps=spec.max_steps)
                future = dask_client.submit(
                    run_one, task, key=f"quadmanip-run-{run.run_id}-{token}", pure=False,
                )
                by_key[future.key] = (run, future)
                futures.append(future)
            completed = as_completed(futures, loop=dask_client.loop)
            del futures
            last_table = time.monotonic()
            try:
                for batch in completed.batches():
                    for future in batch:
                        run, _ = by_key.pop(future.key)
                        try:
                            payload = future.result()
                        except Exception as exc:
                            if _is_lost(exc):
                                outcome.lost += 1
                                continue
                            # e.g. KilledWorker: the run took its worker down, repeatedly
                            payload = {"row": _failed_row(run, exc), "trajectories": None}
                        finally:
                            future.release()
                        row = payload["row"]
                        if payload.get("trajectories") is not None:
                            atomic_write_bytes(_trajectory_path(out, run.run_id),
                                               payload["trajectories"])
                        atomic_write_text(_row_path(out, run.run_id),
                                          json.dumps(row, indent=1) + "\n")
                        rows[run.run_id] = row
                        outcome.ran += 1
                        statuses[str(row.get("status"))] += 1
                        bar.set_postfix_str(_counts_text(statuses), refresh=False)
                        bar.update(1)
                        if on_row is not None:
                            on_row(row)
                    if time.monotonic() - last_table >= TABLE_INTERVAL_S:
                        _write_table(spec, out, rows)
                        last_table = time.monotonic()
            finally:
                completed.clear()
                if by_key:  # interrupted, or an error here: drop what is still queued
                    with contextlib.suppress(Exception):
                        dask_client.cancel([f for _, f in by_key.values()], force=True)
                    by_key.clear()
    finally:
        bar.close()


def _failed_row(run: RunSpec, exc: BaseException) -> dict[str, Any]:
    row = _base_row(run)
    text = str(exc).replace("\n", " ")
    row.update(status="error", message=f"{type(exc).__name__}: {text}"[:2000], warnings=[],
               run_wall_time=None)
    return row


def _counts_text(counts: Counter[str]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
