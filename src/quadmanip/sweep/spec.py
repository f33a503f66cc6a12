"""A sweep file (TOML) → a validated :class:`SweepSpec` with one :class:`RunSpec` per run.

The format (``docs/sweeps.md`` has the full reference)::

    name = "example1_gains"            # optional; default: the file's stem
    base = "example1"                  # a built-in scenario, or a path relative to this file
    seed = 1                           # the sweep seed (default 0)

    [overrides]                        # applied to every run, before the axes
    duration = 60.0

    [axes]                             # dotted scenario paths; crossed as a grid
    "avoidance.detection_radius" = [4.0, 6.0, 8.0]                  # plain values
    "graph.weight" = { values = [0.25, 0.5], also = ["velocity_graph.weight"] }
    "gains.k_p" = { range = [1.0, 5.0, 5] }                         # linspace(start, stop, num)
    "avoidance.safe_distance" = { random = "uniform", low = 1.5, high = 2.5, count = 4 }

    [repetitions]                      # per grid point: randomised initial conditions
    count = 3
    position_jitter = 0.1              # m, std of N(0, σ²) added to every agent position

    [execution]
    scheduler = "tcp://10.0.0.1:8786"  # optional: an existing Dask cluster
    workers = 4                        # optional: size of the embedded LocalCluster
    run_timeout = 600                  # optional: wall-clock s before a run is stopped
    max_steps = 50000                  # optional: solver steps before a run is "stalled"

    [output]
    trajectories = false               # write DIR/trajectories/<run_id>.nc per run

Axes with the same ``zip = "label"`` are paired element by element (equal lengths) instead
of crossed. Each run's seed comes from ``SeedSequence(seed).spawn(n_runs)[index]``; its run
id is a hash of everything that decides its result (the base scenario's text, the overrides,
the swept values, the repetition, the jitter and the seed), so a resumed sweep recognises
the runs it already has. ``max_steps`` is part of the id (it decides results); the other
``[execution]`` keys are not.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.scenario.bounds import LENGTH_MAX
from quadmanip.scenario.limits import check_file_size
from quadmanip.sweep.axes import Axis, check_size, flatten_axes, grid, parse_axis
from quadmanip.sweep.base import base_plugins, check_paths, resolve_base
from quadmanip.sweep.values import (
    canonical_json,
    check_control_characters,
    check_count,
    check_finite,
    finite_number,
    flatten_table,
    is_number,
    jsonable,
    load_toml,
    show_value,
    spec_error,
    suggest_key,
)

__all__ = [
    "RESERVED_COLUMNS",
    "Axis",
    "RunSpec",
    "SweepSpec",
    "load_sweep",
    "parse_sweep",
    "run_seed",
    "sweep_fingerprint",
]

#: Columns every row of the table has besides the swept values and the run summary.
RESERVED_COLUMNS = (
    "run_id",
    "index",
    "point",
    "repetition",
    "seed",
    "status",
    "message",
    "warnings",
    "run_wall_time",
)
#: Most LocalCluster workers a sweep file may ask for.
MAX_WORKERS = 1024

_TOP_KEYS = {
    "name",
    "description",
    "base",
    "seed",
    "strict",
    "overrides",
    "axes",
    "repetitions",
    "execution",
    "output",
}
_SECTION_KEYS = {
    "repetitions": {"count", "position_jitter"},
    "execution": {"scheduler", "workers", "dashboard", "run_timeout", "max_steps"},
    "output": {"trajectories"},
}


# ----------------------------------------------------------------- data
@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs for one run (picklable, no open handles)."""

    index: int  # position in the sweep (grid point major, repetition minor)
    point: int  # grid point
    repetition: int
    seed: int
    run_id: str
    params: dict[str, Any]  # swept path -> value (linked ``also`` paths included)
    overrides: dict[str, Any]  # [overrides] then params: what load_scenario gets
    position_jitter: tuple[float, float, float]


def sweep_fingerprint(name: str, run_ids: Sequence[str]) -> str:
    """What makes two sweeps the same sweep: the name and the run ids, in order.

    A run id already hashes everything that decides a run, so equal fingerprints mean the
    same table; the execution settings (workers, timeouts, …) do not count.
    """
    text = canonical_json({"name": name, "run_ids": list(run_ids)})
    return hashlib.sha256(text.encode()).hexdigest()[:32]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep."""

    name: str
    description: str
    source: str  # the sweep file as a label for messages
    base: str  # as written in the file
    base_kind: str  # "builtin" | "file"
    base_ref: str  # the built-in name, or the file's absolute path
    base_text: str  # the base scenario's TOML text (shipped to remote workers)
    seed: int
    strict: bool
    overrides: dict[str, Any]
    axes: tuple[Axis, ...]
    repetitions: int
    position_jitter: tuple[float, float, float]
    scheduler: str | None
    workers: int | None
    dashboard: str | None
    trajectories: bool
    run_timeout: float | None
    max_steps: int | None
    runs: tuple[RunSpec, ...] = field(repr=False)
    text: str = field(default="", repr=False)  # the sweep file's own text
    # The base scenario's plugins: (absolute path, text), shipped to the workers like it.
    plugins: tuple[tuple[str, str], ...] = field(default=(), repr=False)

    @property
    def param_columns(self) -> list[str]:
        """The table columns of the swept values, in axis order."""
        return [p for axis in self.axes for p in axis.paths]

    @property
    def fingerprint(self) -> str:
        """:func:`sweep_fingerprint` of this sweep (stored in DIR/sweep.json)."""
        return sweep_fingerprint(self.name, [r.run_id for r in self.runs])

    def manifest(self) -> dict[str, Any]:
        """A JSON-ready description (written to DIR/sweep.json)."""
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "fingerprint": self.fingerprint,
            "base": self.base,
            "base_sha256": hashlib.sha256(self.base_text.encode()).hexdigest(),
            "seed": self.seed,
            "strict": self.strict,
            "overrides": jsonable(self.overrides),
            "axes": [
                {
                    "path": a.path,
                    "kind": a.kind,
                    "values": jsonable(list(a.values)),
                    "also": list(a.also),
                    "zip": a.zip,
                }
                for a in self.axes
            ],
            "repetitions": self.repetitions,
            "position_jitter": list(self.position_jitter),
            "trajectories": self.trajectories,
            "run_timeout": self.run_timeout,
            "max_steps": self.max_steps,
            "n_runs": len(self.runs),
            "run_ids": [r.run_id for r in self.runs],
            **({"plugins": [path for path, _ in self.plugins]} if self.plugins else {}),
        }


def run_seed(sweep_seed: int, index: int) -> int:
    """``SeedSequence(sweep_seed).spawn(n)[index]`` as a 32-bit integer seed."""
    child = np.random.SeedSequence(sweep_seed, spawn_key=(index,))
    return int(child.generate_state(1, dtype=np.uint32)[0])


# ----------------------------------------------------------------- sections
def _check_sections(label: str, raw: Mapping[str, Any]) -> None:
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        key = sorted(unknown)[0]
        raise spec_error(label, key, f"unknown key; {suggest_key(key, _TOP_KEYS)}")
    for section, keys in _SECTION_KEYS.items():
        table = raw.get(section, {})
        if not isinstance(table, Mapping):
            raise spec_error(
                label, section, f"must be a table [{section}], got {show_value(table)}"
            )
        bad = set(table) - keys
        if bad:
            key = sorted(bad)[0]
            raise spec_error(label, f"{section}.{key}", f"unknown key; {suggest_key(key, keys)}")


def _overrides(label: str, raw: Mapping[str, Any], raw_base: dict) -> dict[str, Any]:
    overrides_raw = raw.get("overrides", {})
    if not isinstance(overrides_raw, Mapping):
        raise spec_error(
            label, "overrides", "must be a table of dotted paths, e.g. duration = 10.0"
        )
    overrides = flatten_table(overrides_raw)
    for path, value in overrides.items():
        check_control_characters(label, f'overrides."{path}"', path)
        check_finite(label, f'overrides."{path}"', value)
    check_paths(label, "overrides", raw_base, overrides)
    return overrides


def _jitter(label: str, reps: Mapping[str, Any]) -> tuple[float, float, float]:
    jitter_raw = reps.get("position_jitter", 0.0)
    if is_number(jitter_raw):
        jitter_list = [jitter_raw] * 3
    elif isinstance(jitter_raw, list) and len(jitter_raw) == 3:
        jitter_list = list(jitter_raw)
    else:
        raise spec_error(
            label,
            "repetitions.position_jitter",
            f"must be a std in m or [σx, σy, σz], got {show_value(jitter_raw)}",
        )
    jitter: list[float] = []
    for value in jitter_list:
        sigma = finite_number(label, "repetitions.position_jitter", value, "the std")
        if not 0 <= sigma <= LENGTH_MAX:
            raise spec_error(
                label,
                "repetitions.position_jitter",
                f"must be in [0, {LENGTH_MAX:g}] m (a position's own bound), got {sigma:g}",
            )
        jitter.append(sigma)
    return jitter[0], jitter[1], jitter[2]


def _execution(label: str, execution: Mapping[str, Any]) -> dict[str, Any]:
    scheduler = execution.get("scheduler")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise spec_error(label, "execution.scheduler", 'must be an address like "tcp://HOST:8786"')
    workers = execution.get("workers")
    if workers is not None:
        workers = check_count(label, "execution.workers", workers, maximum=MAX_WORKERS)
    dashboard = execution.get("dashboard", False)
    if dashboard is True:
        dashboard = ":8787"
    elif dashboard is False:
        dashboard = None
    elif not isinstance(dashboard, str):
        raise spec_error(label, "execution.dashboard", 'must be true, false or an address ":8787"')
    run_timeout = execution.get("run_timeout")
    if run_timeout is not None:
        run_timeout = finite_number(label, "execution.run_timeout", run_timeout, "the timeout")
        if run_timeout <= 0:
            raise spec_error(label, "execution.run_timeout", "must be > 0 s of wall time")
    max_steps = execution.get("max_steps")
    if max_steps is not None:
        max_steps = check_count(label, "execution.max_steps", max_steps)
    return {
        "scheduler": scheduler,
        "workers": workers,
        "dashboard": dashboard,
        "run_timeout": run_timeout,
        "max_steps": max_steps,
    }


def _axes(
    label: str, raw: Mapping[str, Any], seed: int, overrides: Mapping[str, Any], raw_base: dict
) -> list[Axis]:
    axes_raw = raw.get("axes", {})
    if not isinstance(axes_raw, Mapping):
        raise spec_error(label, "axes", 'must be a table, e.g. [axes] "graph.weight" = [0.25, 0.5]')
    flat = flatten_axes(axes_raw)
    check_size(label, flat, raw.get("repetitions", {}).get("count", 1))  # before building
    axes = [parse_axis(label, p, v, seed) for p, v in flat.items()]
    seen: dict[str, str] = {}
    for axis in axes:
        for p in axis.paths:
            if p in RESERVED_COLUMNS:
                raise spec_error(
                    label,
                    f'axes."{axis.path}"',
                    f"'{p}' is a column of the results table; sweep another field",
                )
            if p in seen:
                raise spec_error(
                    label,
                    f'axes."{axis.path}"',
                    f"'{p}' is already swept by axes.\"{seen[p]}\"; sweep each path once",
                )
            if p in overrides:
                raise spec_error(
                    label,
                    f'axes."{axis.path}"',
                    f"'{p}' is also in [overrides]; remove it from one of them",
                )
            seen[p] = axis.path
        check_paths(
            label,
            f'axes."{axis.path}"',
            raw_base,
            {**overrides, **{p: axis.values[0] for p in axis.paths}},
        )
    return axes


# ----------------------------------------------------------------- public
def parse_sweep(
    text: str, label: str = "sweep", directory: Path | None = None, default_name: str = "sweep"
) -> SweepSpec:
    """Parse and validate a sweep file's text; relative paths resolve against ``directory``."""
    label = one_line(label)
    raw = load_toml(label, text)
    _check_sections(label, raw)
    name = raw.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise spec_error(label, "name", f"must be a non-empty string, got {show_value(name)}")
    if one_line(name) != name:
        raise spec_error(
            label, "name", f"{show_value(name)} holds a control character; write it on one line"
        )
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise spec_error(label, "description", f"must be a string, got {show_value(description)}")
    seed = check_count(label, "seed", raw.get("seed", 0), minimum=0, maximum=2**63 - 1)
    strict = raw.get("strict", False)
    if not isinstance(strict, bool):
        raise spec_error(label, "strict", f"must be true or false, got {show_value(strict)}")
    if "base" not in raw:
        raise spec_error(
            label,
            "base",
            'is required: a built-in scenario (e.g. base = "example1") '
            "or a scenario file relative to the sweep file",
        )
    base_kind, base_ref, base_text = resolve_base(label, raw["base"], directory)
    raw_base = load_toml(label, base_text, f"base ({raw['base']})")
    overrides = _overrides(label, raw, raw_base)
    reps = raw.get("repetitions", {})
    count = check_count(label, "repetitions.count", reps.get("count", 1))
    jitter = _jitter(label, reps)
    axes = _axes(label, raw, seed, overrides, raw_base)
    execution = _execution(label, raw.get("execution", {}))
    trajectories = raw.get("output", {}).get("trajectories", False)
    if not isinstance(trajectories, bool):
        raise spec_error(
            label, "output.trajectories", f"must be true or false, got {show_value(trajectories)}"
        )
    plugins = base_plugins(label, base_kind, base_ref, raw_base)
    decides = "\0".join([base_text, *(text for _, text in plugins)])  # plugins decide too
    runs = _runs(
        label,
        grid(label, axes),
        count,
        seed,
        strict,
        overrides,
        jitter,
        base_sha=hashlib.sha256(decides.encode()).hexdigest(),
        max_steps=execution["max_steps"],
    )
    return SweepSpec(
        name=name.strip(),
        description=description,
        source=label,
        base=raw["base"],
        base_kind=base_kind,
        base_ref=base_ref,
        base_text=base_text,
        seed=seed,
        strict=strict,
        overrides=overrides,
        axes=tuple(axes),
        repetitions=count,
        position_jitter=jitter,
        trajectories=trajectories,
        runs=tuple(runs),
        text=text,
        plugins=plugins,
        **execution,
    )


def _runs(
    label: str,
    points: list[dict[str, Any]],
    count: int,
    seed: int,
    strict: bool,
    overrides: dict[str, Any],
    jitter: tuple[float, float, float],
    base_sha: str,
    max_steps: int | None,
) -> list[RunSpec]:
    runs: list[RunSpec] = []
    ids: set[str] = set()
    for point_index, point in enumerate(points):
        for rep in range(count):
            index = len(runs)
            seed_i = run_seed(seed, index)
            run_overrides = {**overrides, **point}
            identity = {
                "base_sha256": base_sha,
                "strict": strict,
                "overrides": run_overrides,
                "repetition": rep,
                "position_jitter": list(jitter),
                "seed": seed_i,
            }
            if max_steps is not None:  # it decides results, unlike the other [execution] keys
                identity["max_steps"] = max_steps
            run_id = hashlib.sha256(canonical_json(identity).encode()).hexdigest()[:16]
            if run_id in ids:
                raise spec_error(
                    label,
                    "axes",
                    "two runs have the same parameters (repeated "
                    "values on an axis?); make every grid point distinct",
                )
            ids.add(run_id)
            runs.append(
                RunSpec(
                    index=index,
                    point=point_index,
                    repetition=rep,
                    seed=seed_i,
                    run_id=run_id,
                    params=dict(point),
                    overrides=run_overrides,
                    position_jitter=jitter,
                )
            )
    return runs


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (:class:`QuadmanipInputError` with one line if bad)."""
    p = Path(path)
    label = one_line(str(path))
    try:
        is_file = p.is_file()
    except (OSError, ValueError):
        is_file = False
    if not is_file:
        try:
            hint = "it is a directory" if p.is_dir() else "no such file"
        except (OSError, ValueError):
            hint = "no such file"
        raise QuadmanipInputError(f"{label}: {hint}; give the path of a sweep .toml file")
    check_file_size(label, p, what="sweep")
    try:
        text = p.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise QuadmanipInputError(one_line(f"{label}: cannot be read ({exc})")) from None
    return parse_sweep(text, label=label, directory=p.parent, default_name=p.stem)
