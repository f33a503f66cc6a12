"""What a Dask worker runs for one sweep point: :func:`run_one` on a :class:`RunTask`.

A task carries the run and its base scenario's text, so a worker on another machine needs
no shared disk. A run never raises: a scenario the loader rejects is a row with status
``invalid``, an exception one with ``error``, and the step and wall-clock budgets stop a
run as ``stalled`` or ``timeout`` (the summary covers what was simulated). A continuous
run whose closed loop leaves physics ends as ``unphysical`` in the simulator itself
(:mod:`quadmanip.sim.monitor`), long before ``max_steps``.
"""

from __future__ import annotations

import contextlib
import hashlib
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError
from quadmanip.sweep.spec import RunSpec

__all__ = ["RunStalled", "RunTask", "RunTimeout", "base_row", "run_one"]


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
    plugins: tuple[tuple[str, str], ...] = ()  # the base's plugin files: (absolute path, text)


def base_row(run: RunSpec) -> dict[str, Any]:
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "index": run.index,
        "point": run.point,
        "repetition": run.repetition,
        "seed": run.seed,
    }
    row.update(run.params)
    return row


def _base_source(task: RunTask) -> str:
    """What load_scenario should read: the built-in name, the file, or a local copy of it."""
    if task.base_kind == "builtin":
        return task.base_ref
    return _local(task.base_ref, task.base_text)


def _local(ref: str, text: str) -> str:
    """The file ``ref`` if it holds ``text`` here, else a private copy of ``text``."""
    path = Path(ref)
    with contextlib.suppress(OSError, UnicodeDecodeError):
        if path.is_file() and path.read_text("utf-8") == text:
            return str(path)
    # A worker on another machine: a private copy under the same file name.
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    copy = Path(tempfile.gettempdir()) / f"quadmanip-sweep-{digest}" / path.name
    if not copy.is_file():
        from quadmanip.io.results import atomic_write_text

        atomic_write_text(copy, text)
    return str(copy)


def _load(task: RunTask) -> Any:
    import numpy as np

    from quadmanip.scenario import load_scenario

    run = task.run
    source = _base_source(task)
    overrides: dict[str, Any] = dict(run.overrides)
    overrides.setdefault("seed", run.seed)
    if task.plugins:  # absolute, so they load wherever the base scenario's copy lies
        overrides["plugins"] = [_local(path, text) for path, text in task.plugins]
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
    if event.kind == "unphysical" and len(event.agents) == 1:  # the wording
        return f"agent {event.agents[0]} at t = {event.time:.4g} s: {text}".replace("\n", " ")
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
    row = base_row(task.run)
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
            from quadmanip.analysis.metrics import summarize
            from quadmanip.scenario.build import simulate

            scenario = _load(task)
            result = simulate(scenario, progress=progress)
            summary = summarize(result)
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
        row.update(
            status="timeout",
            message=(
                f"stopped by run_timeout = {task.timeout:g} s of wall time at t = "
                f"{float(state['t']):.4g} s simulated"
            ),
        )
    elif state["stopped"] == "stalled":
        row.update(
            status="stalled",
            message=(
                f"stopped after max_steps = {task.max_steps} solver steps at t = "
                f"{float(state['t']):.4g} s simulated"
            ),
        )
    row["warnings"] = sorted(seen)
    row["run_wall_time"] = time.perf_counter() - start
    return {"row": row, "trajectories": trajectories}
