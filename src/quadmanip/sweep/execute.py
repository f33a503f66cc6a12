"""Run a sweep on Dask distributed, one task per run, resumable from its row files.

Layout of the output folder ``DIR``::

    sweep.json              what was swept (manifest and fingerprint; rewritten on every start)
    sweep.toml              a copy of the sweep file
    runs/<run_id>.json      one row per finished run, written atomically as it finishes
    runs.parquet            the table: every row file of this sweep, in run order
    trajectories/<id>.nc    per-run trajectories, only with [output] trajectories = true

A run's row file appears only after its trajectories (if asked for), so a row file means
"this run is done". On start, runs whose row file exists are skipped; the table is rebuilt
from the row files after each batch of completions and at the end, so a sweep killed at
any moment and started again finishes with the same table as one that was never stopped.
A folder is resumed only by the sweep that wrote it (:mod:`quadmanip.sweep.folder`).

Tasks go to an embedded :class:`distributed.LocalCluster` (one single-threaded worker
process per core, at most one per pending run) or, with a scheduler address, to an existing
Dask cluster. The client machine writes every file, so remote workers need no shared disk.
The worker side is :mod:`quadmanip.sweep.worker`, the rows and table
:mod:`quadmanip.sweep.table`.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import secrets
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError
from quadmanip.sweep.folder import LOCK_NAME, MANIFEST_NAME, SWEEP_COPY_NAME, sweep_folder
from quadmanip.sweep.spec import RunSpec, SweepSpec
from quadmanip.sweep.table import (
    FAILED_STATUSES,
    ROWS_DIR,
    TABLE_NAME,
    TRAJECTORIES_DIR,
    build_table,
    load_rows,
    read_table,
    row_path,
    trajectory_path,
    write_table,
)
from quadmanip.sweep.worker import RunStalled, RunTask, RunTimeout, base_row, run_one

__all__ = [
    "FAILED_STATUSES",
    "LOCK_NAME",
    "MANIFEST_NAME",
    "ROWS_DIR",
    "SWEEP_COPY_NAME",
    "TABLE_NAME",
    "TRAJECTORIES_DIR",
    "RunStalled",
    "RunTask",
    "RunTimeout",
    "SweepOutcome",
    "build_table",
    "load_rows",
    "read_table",
    "run_one",
    "run_sweep",
]

TABLE_INTERVAL_S = 2.0  # at most one table rebuild per this many seconds (and one at the end)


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
def _client(
    spec: SweepSpec, scheduler: str | None, workers: int | None, pending: int
) -> Iterator[Any]:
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
                    print(
                        f"quadmanip: the scheduler at {address} has no workers yet; the runs "
                        f"start when one joins (dask worker {address} --nthreads 1)",
                        file=sys.stderr,
                    )
            yield client
        finally:
            client.close()
        return
    n = max(1, min(workers or spec.workers or _cores(), pending))
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        silence_logs=logging.ERROR,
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
    overwrite: bool = False,
) -> SweepOutcome:
    """Run every unfinished run of ``spec`` and write ``out_dir`` (see the module doc).

    ``client``: an existing :class:`distributed.Client` to use (it is left open); else
    ``scheduler`` (or the sweep's ``[execution] scheduler``) names a cluster to connect to,
    else a LocalCluster of ``workers`` processes (default: one per core) is started.
    A KeyboardInterrupt (Ctrl-C, or SIGTERM turned into one by the command line) cancels
    what is running, writes the table of what finished and re-raises.

    A folder that holds another sweep (a different fingerprint in its ``sweep.json``) is
    refused with a :class:`QuadmanipInputError` unless ``overwrite``; nothing is created
    or started before that check.
    """
    out = Path(out_dir)
    with sweep_folder(spec, out, overwrite):
        rows = load_rows(spec, out)
        skipped = len(rows)
        pending = [r for r in spec.runs if r.run_id not in rows]
        outcome = SweepOutcome(
            out_dir=out, table=out / TABLE_NAME, total=len(spec.runs), skipped=skipped, ran=0
        )
        try:
            if pending:
                _execute(
                    spec, out, pending, rows, outcome, scheduler, workers, progress, client, on_row
                )
        except KeyboardInterrupt:
            outcome.interrupted = True
            raise
        finally:
            write_table(spec, out, rows)
            outcome.counts = dict(Counter(str(r.get("status")) for r in rows.values()))
    return outcome


def _execute(
    spec: SweepSpec,
    out: Path,
    pending: list[RunSpec],
    rows: dict[str, dict[str, Any]],
    outcome: SweepOutcome,
    scheduler: str | None,
    workers: int | None,
    progress: bool,
    client: Any | None,
    on_row: Callable[[dict[str, Any]], None] | None,
) -> None:
    from distributed import as_completed
    from tqdm import tqdm

    from quadmanip.io.results import atomic_write_bytes, atomic_write_text

    bar = tqdm(
        total=len(spec.runs),
        initial=len(rows),
        unit="run",
        disable=not progress,
        dynamic_ncols=True,
        file=sys.stderr,
        desc=spec.name,
    )
    statuses = Counter(str(r.get("status")) for r in rows.values())
    bar.set_postfix_str(_counts_text(statuses), refresh=False)
    owned = (
        contextlib.nullcontext(client)
        if client is not None
        else _client(spec, scheduler, workers, len(pending))
    )
    try:
        with owned as dask_client:
            token = secrets.token_hex(4)
            by_key: dict[str, tuple[RunSpec, Any]] = {}
            futures = []
            for run in pending:
                task = RunTask(
                    run=run,
                    base_kind=spec.base_kind,
                    base_ref=spec.base_ref,
                    base_text=spec.base_text,
                    strict=spec.strict,
                    trajectories=spec.trajectories,
                    timeout=spec.run_timeout,
                    max_steps=spec.max_steps,
                    plugins=spec.plugins,
                )
                future = dask_client.submit(
                    run_one,
                    task,
                    key=f"quadmanip-run-{run.run_id}-{token}",
                    pure=False,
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
                            atomic_write_bytes(
                                trajectory_path(out, run.run_id), payload["trajectories"]
                            )
                        atomic_write_text(
                            row_path(out, run.run_id), json.dumps(row, indent=1) + "\n"
                        )
                        rows[run.run_id] = row
                        outcome.ran += 1
                        statuses[str(row.get("status"))] += 1
                        bar.set_postfix_str(_counts_text(statuses), refresh=False)
                        bar.update(1)
                        if on_row is not None:
                            on_row(row)
                    if time.monotonic() - last_table >= TABLE_INTERVAL_S:
                        write_table(spec, out, rows)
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
    row = base_row(run)
    text = str(exc).replace("\n", " ")
    row.update(
        status="error",
        message=f"{type(exc).__name__}: {text}"[:2000],
        warnings=[],
        run_wall_time=None,
    )
    return row


def _counts_text(counts: Counter[str]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
