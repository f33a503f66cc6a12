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

import difflib
import hashlib
import itertools
import json
import math
import tomllib
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError

__all__ = [
    "RESERVED_COLUMNS",
    "Axis",
    "RunSpec",
    "SweepSpec",
    "load_sweep",
    "parse_sweep",
]

#: Columns every row of the table has besides the swept values and the run summary.
RESERVED_COLUMNS = ("run_id", "index", "point", "repetition", "seed", "status", "message",
                    "warnings", "run_wall_time")

_TOP_KEYS = {"name", "description", "base", "seed", "strict", "overrides", "axes",
             "repetitions", "execution", "output"}
_AXIS_KEYS = {"values", "range", "logrange", "random", "low", "high", "mean", "std", "count",
              "also", "zip"}
_AXIS_KINDS = ("values", "range", "logrange", "random")
_RANDOM = ("uniform", "loguniform", "normal", "integers")
_SECTION_KEYS = {
    "repetitions": {"count", "position_jitter"},
    "execution": {"scheduler", "workers", "dashboard", "run_timeout", "max_steps"},
    "output": {"trajectories"},
}


# ----------------------------------------------------------------- data
@dataclass(frozen=True)
class Axis:
    """One swept scenario path and its values; ``also`` paths take the same value."""

    path: str
    values: tuple[Any, ...]
    also: tuple[str, ...] = ()
    zip: str | None = None
    kind: str = "values"

    @property
    def paths(self) -> tuple[str, ...]:
        return (self.path, *self.also)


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

    @property
    def param_columns(self) -> list[str]:
        """The table columns of the swept values, in axis order."""
        return [p for axis in self.axes for p in axis.paths]

    def manifest(self) -> dict[str, Any]:
        """A JSON-ready description (written to DIR/sweep.json)."""
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "base": self.base,
            "base_sha256": hashlib.sha256(self.base_text.encode()).hexdigest(),
            "seed": self.seed,
            "strict": self.strict,
            "overrides": _jsonable(self.overrides),
            "axes": [
                {"path": a.path, "kind": a.kind, "values": _jsonable(list(a.values)),
                 "also": list(a.also), "zip": a.zip}
                for a in self.axes
            ],
            "repetitions": self.repetitions,
            "position_jitter": list(self.position_jitter),
            "trajectories": self.trajectories,
            "run_timeout": self.run_timeout,
            "max_steps": self.max_steps,
            "n_runs": len(self.runs),
            "run_ids": [r.run_id for r in self.runs],
        }


# ----------------------------------------------------------------- helpers
def _err(label: str, where: str, problem: str) -> QuadmanipInputError:
    text = f"{label}: {where}: {problem}" if where else f"{label}: {problem}"
    return QuadmanipInputError(text.replace("\n", " "))


def _show(value: Any) -> str:
    text = json.dumps(_jsonable(value)) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _suggest(word: str, options: set[str] | list[str]) -> str:
    close = difflib.get_close_matches(word, sorted(options), n=1, cutoff=0.6)
    if close:
        return f"did you mean '{close[0]}'?"
    return "valid keys: " + ", ".join(sorted(options))


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if hasattr(value, "isoformat"):
        return value.isoformat()
    return value


def _canonical(value: Any) -> str:
    """JSON with sorted keys and floats written by repr (exact), for hashing."""
    return json.dumps(_jsonable(value), sort_keys=True, separators=(",", ":"), allow_nan=True)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _finite(label: str, where: str, value: Any, what: str) -> float:
    if not _is_number(value) or not math.isfinite(float(value)):
        raise _err(label, where, f"{what} must be a finite number, got {_show(value)}")
    return float(value)


def _count(label: str, where: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _err(label, where, f"must be an integer ≥ {minimum}, got {_show(value)}")
    return int(value)


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested TOML tables → dotted paths (``avoidance.safe_distance = 2`` written bare)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(_flatten(value, path))
        else:
            out[path] = value
    return out


def _flatten_axes(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Like :func:`_flatten`, but a table with axis keys (values, range, …) is a leaf."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping) and not (set(value) & _AXIS_KEYS):
            out.update(_flatten_axes(value, path))
        else:
            out[path] = value
    return out


def _axis_rng(seed: int, path: str) -> np.random.Generator:
    # Independent of the per-run seeds (a different entropy pool than SeedSequence(seed)).
    return np.random.default_rng(np.random.SeedSequence([seed, 0xA7E5, zlib.crc32(path.encode())]))


def run_seed(sweep_seed: int, index: int) -> int:
    """``SeedSequence(sweep_seed).spawn(n)[index]`` as a 32-bit integer seed."""
    child = np.random.SeedSequence(sweep_seed, spawn_key=(index,))
    return int(child.generate_state(1, dtype=np.uint32)[0])


# ----------------------------------------------------------------- axes
def _parse_axis(label: str, path: str, raw: Any, seed: int) -> Axis:
    where = f'axes."{path}"'
    if isinstance(raw, list):
        if not raw:
            raise _err(label, where, "has no values; give at least one, e.g. [0.25, 0.5]")
        raw = {"values": raw}
    if not isinstance(raw, Mapping):
        raise _err(
            label, where, f"expected a list of values or a table like {{ values = [...] }}, "
            f"{{ range = [start, stop, num] }} or {{ random = \"uniform\", low = .., high = .., "
            f"count = n }}; got {_show(raw)}"
        )
    unknown = set(raw) - _AXIS_KEYS
    if unknown:
        key = sorted(unknown)[0]
        raise _err(label, f"{where}.{key}", f"unknown key; {_suggest(key, _AXIS_KEYS)}")
    kinds = [k for k in _AXIS_KINDS if k in raw]
    if len(kinds) != 1:
        raise _err(
            label, where, "needs exactly one of values, range, logrange or random"
            + (f" (got {', '.join(kinds)})" if kinds else "")
        )
    kind = kinds[0]
    also = raw.get("also", [])
    if isinstance(also, str):
        also = [also]
    if not isinstance(also, list) or not all(isinstance(a, str) and a.strip() for a in also):
        raise _err(label, f"{where}.also", f"must be a list of dotted paths, got {_show(also)}")
    zip_label = raw.get("zip")
    if zip_label is not None and (not isinstance(zip_label, str) or not zip_label.strip()):
        raise _err(label, f"{where}.zip", f"must be a non-empty label, got {_show(zip_label)}")
    extra_for = {
        "values": set(),
        "range": set(),
        "logrange": set(),
        "random": {"low", "high", "mean", "std", "count"},
    }[kind]
    stray = set(raw) & {"low", "high", "mean", "std", "count"} - extra_for
    if stray:
        raise _err(label, f"{where}.{sorted(stray)[0]}", f"only applies to random axes, not {kind}")

    values: list[Any]
    if kind == "values":
        values = raw["values"]
        if not isinstance(values, list) or not values:
            raise _err(label, f"{where}.values", "must be a non-empty list, e.g. [0.25, 0.5]")
    elif kind in ("range", "logrange"):
        spec = raw[kind]
        if not isinstance(spec, list) or len(spec) != 3:
            raise _err(label, f"{where}.{kind}", f"must be [start, stop, num], got {_show(spec)}")
        start = _finite(label, f"{where}.{kind}", spec[0], "start")
        stop = _finite(label, f"{where}.{kind}", spec[1], "stop")
        num = _count(label, f"{where}.{kind}[2] (num)", spec[2])
        if kind == "range":
            values = np.linspace(start, stop, num).tolist()
        else:
            if start <= 0 or stop <= 0:
                raise _err(label, f"{where}.logrange", "start and stop must be > 0")
            values = np.geomspace(start, stop, num).tolist()
    else:
        dist = raw["random"]
        if dist not in _RANDOM:
            raise _err(label, f"{where}.random", f"must be one of {', '.join(_RANDOM)}, "
                       f"got {_show(dist)}")
        if "count" not in raw:
            raise _err(label, f"{where}.count", "is required for a random axis (how many draws)")
        count = _count(label, f"{where}.count", raw["count"])
        need = ("mean", "std") if dist == "normal" else ("low", "high")
        stray = set(raw) & {"low", "high", "mean", "std"} - set(need)
        if stray:
            raise _err(label, f"{where}.{sorted(stray)[0]}", f"does not apply to {dist}; "
                       f"use {' and '.join(need)}")
        for k in need:
            if k not in raw:
                raise _err(label, f"{where}.{k}", f"is required for random = {dist!r}")
        a = _finite(label, f"{where}.{need[0]}", raw[need[0]], need[0])
        b = _finite(label, f"{where}.{need[1]}", raw[need[1]], need[1])
        rng = _axis_rng(seed, path)
        if dist == "normal":
            if b < 0:
                raise _err(label, f"{where}.std", f"must be ≥ 0, got {b:g}")
            values = rng.normal(a, b, count).tolist()
        else:
            if b < a:
                raise _err(label, f"{where}.high", f"must be ≥ low ({a:g}), got {b:g}")
            if dist == "uniform":
                values = rng.uniform(a, b, count).tolist()
            elif dist == "loguniform":
                if a <= 0:
                    raise _err(label, f"{where}.low", "must be > 0 for loguniform")
                values = np.exp(rng.uniform(math.log(a), math.log(b), count)).tolist()
            else:
                if a != int(a) or b != int(b):
                    raise _err(label, where, "low and high must be integers for integers")
                values = rng.integers(int(a), int(b), count, endpoint=True).tolist()
    if kind != "random":
        seen = [_canonical(v) for v in values]
        for pos, text in enumerate(seen):
            if text in seen[:pos]:
                raise _err(label, where, f"has the value {_show(values[pos])} more than once; "
                           "every grid point must differ (use [repetitions] for repeats)")
    kind_label = f"random:{raw['random']}" if kind == "random" else kind
    return Axis(path=path, values=tuple(values), also=tuple(a.strip() for a in also),
                zip=zip_label, kind=kind_label)


def _grid(label: str, axes: list[Axis]) -> list[dict[str, Any]]:
    """The grid points: zipped groups crossed in file order; each a dict path → value."""
    groups: dict[str, list[Axis]] = {}
    order: list[list[Axis]] = []
    for axis in axes:
        if axis.zip is None:
            order.append([axis])
        elif axis.zip in groups:
            groups[axis.zip].append(axis)
        else:
            groups[axis.zip] = [axis]
            order.append(groups[axis.zip])
    factors: list[list[dict[str, Any]]] = []
    for group in order:
        n = len(group[0].values)
        for axis in group[1:]:
            if len(axis.values) != n:
                raise _err(
                    label, f'axes."{axis.path}"', f"has {len(axis.values)} values but "
                    f'axes."{group[0].path}" ({n}) shares zip = "{axis.zip}"; zipped axes need '
                    "equal lengths"
                )
        factors.append([
            {p: axis.values[k] for axis in group for p in axis.paths} for k in range(n)
        ])
    points = []
    for combo in itertools.product(*factors):
        point: dict[str, Any] = {}
        for part in combo:
            point.update(part)
        points.append(point)
    return points


# ----------------------------------------------------------------- base scenario
def _builtin_names() -> list[str]:
    from quadmanip.scenario import list_builtin

    return [name for name, _ in list_builtin()]


def _resolve_base(label: str, base: Any, where_dir: Path | None) -> tuple[str, str, str]:
    """(kind, ref, text) of the base scenario."""
    if not isinstance(base, str) or not base.strip():
        raise _err(label, "base", f"must be a built-in scenario name or a path, got {_show(base)}")
    names = _builtin_names()
    candidate = Path(base)
    if where_dir is not None and not candidate.is_absolute():
        candidate = where_dir / candidate
    if candidate.is_file():
        try:
            return "file", str(candidate.resolve()), candidate.read_text("utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise _err(label, "base", f"{candidate}: cannot be read ({exc})") from None
    if base in names:
        text = resources.files("quadmanip.scenario").joinpath("builtin", f"{base}.toml")
        return "builtin", base, text.read_text("utf-8")
    close = difflib.get_close_matches(base, names, n=1)
    hint = f"did you mean '{close[0]}'?" if close else (
        f"use one of {', '.join(names)} or a .toml path relative to the sweep file"
    )
    raise _err(label, "base", f"{base!r} is neither a built-in scenario nor a file; {hint}")


def _check_paths(label: str, where: str, raw_base: dict, values: Mapping[str, Any]) -> None:
    """Unknown dotted paths fail now, not in every run (values are checked per run)."""
    from quadmanip.scenario import apply_overrides

    try:
        apply_overrides(raw_base, values)
    except QuadmanipInputError as exc:
        raise _err(label, where, str(exc)) from None


# ----------------------------------------------------------------- public
def parse_sweep(text: str, label: str = "sweep", directory: Path | None = None,
                default_name: str = "sweep") -> SweepSpec:
    """Parse and validate a sweep file's text; relative paths resolve against ``directory``."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _err(label, "", f"not valid TOML: {exc}; fix the syntax there") from None
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        key = sorted(unknown)[0]
        raise _err(label, key, f"unknown key; {_suggest(key, _TOP_KEYS)}")
    for section, keys in _SECTION_KEYS.items():
        table = raw.get(section, {})
        if not isinstance(table, Mapping):
            raise _err(label, section, f"must be a table [{section}]")
        bad = set(table) - keys
        if bad:
            key = sorted(bad)[0]
            raise _err(label, f"{section}.{key}", f"unknown key; {_suggest(key, keys)}")

    name = raw.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise _err(label, "name", f"must be a non-empty string, got {_show(name)}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise _err(label, "description", "must be a string")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(label, "seed", f"must be an integer ≥ 0, got {_show(seed)}")
    strict = raw.get("strict", False)
    if not isinstance(strict, bool):
        raise _err(label, "strict", "must be true or false")
    if "base" not in raw:
        raise _err(label, "base", 'is required: a built-in scenario (e.g. base = "example1") '
                   "or a scenario file relative to the sweep file")
    base_kind, base_ref, base_text = _resolve_base(label, raw["base"], directory)
    try:
        raw_base = tomllib.loads(base_text)
    except tomllib.TOMLDecodeError as exc:
        raise _err(label, "base", f"{raw['base']}: not valid TOML: {exc}") from None

    overrides_raw = raw.get("overrides", {})
    if not isinstance(overrides_raw, Mapping):
        raise _err(label, "overrides", "must be a table of dotted paths, e.g. duration = 10.0")
    overrides = _flatten(overrides_raw)
    _check_paths(label, "overrides", raw_base, overrides)

    axes_raw = raw.get("axes", {})
    if not isinstance(axes_raw, Mapping):
        raise _err(label, "axes", 'must be a table, e.g. [axes] "graph.weight" = [0.25, 0.5]')
    axes = [_parse_axis(label, p, v, seed) for p, v in _flatten_axes(axes_raw).items()]
    seen: dict[str, str] = {}
    for axis in axes:
        for p in axis.paths:
            if p in RESERVED_COLUMNS:
                raise _err(label, f'axes."{axis.path}"', f"'{p}' is a column of the results "
                           "table; sweep another field")
            if p in seen:
                raise _err(label, f'axes."{axis.path}"', f"'{p}' is already swept by "
                           f'axes."{seen[p]}"; sweep each path once')
            if p in overrides:
                raise _err(label, f'axes."{axis.path}"', f"'{p}' is also in [overrides]; "
                           "remove it from one of them")
            seen[p] = axis.path
        _check_paths(label, f'axes."{axis.path}"', raw_base,
                     {**overrides, **{p: axis.values[0] for p in axis.paths}})

    reps = raw.get("repetitions", {})
    count = _count(label, "repetitions.count", reps.get("count", 1))
    jitter_raw = reps.get("position_jitter", 0.0)
    if _is_number(jitter_raw):
        jitter_list = [jitter_raw] * 3
    elif isinstance(jitter_raw, list) and len(jitter_raw) == 3:
        jitter_list = list(jitter_raw)
    else:
        raise _err(label, "repetitions.position_jitter", "must be a std in m or [σx, σy, σz], "
                   f"got {_show(jitter_raw)}")
    jitter: list[float] = []
    for value in jitter_list:
        sigma = _finite(label, "repetitions.position_jitter", value, "the std")
        if sigma < 0:
            raise _err(label, "repetitions.position_jitter", f"must be ≥ 0, got {sigma:g}")
        jitter.append(sigma)

    execution = raw.get("execution", {})
    scheduler = execution.get("scheduler")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise _err(label, "execution.scheduler", 'must be an address like "tcp://HOST:8786"')
    workers = execution.get("workers")
    if workers is not None:
        workers = _count(label, "execution.workers", workers)
    dashboard = execution.get("dashboard", False)
    if dashboard is True:
        dashboard = ":8787"
    elif dashboard is False:
        dashboard = None
    elif not isinstance(dashboard, str):
        raise _err(label, "execution.dashboard", 'must be true, false or an address ":8787"')
    run_timeout = execution.get("run_timeout")
    if run_timeout is not None:
        run_timeout = _finite(label, "execution.run_timeout", run_timeout, "the timeout")
        if run_timeout <= 0:
            raise _err(label, "execution.run_timeout", "must be > 0 s of wall time")
    max_steps = execution.get("max_steps")
    if max_steps is not None:
        max_steps = _count(label, "execution.max_steps", max_steps)
    trajectories = raw.get("output", {}).get("trajectories", False)
    if not isinstance(trajectories, bool):
        raise _err(label, "output.trajectories", "must be true or false")

    base_sha = hashlib.sha256(base_text.encode()).hexdigest()
    points = _grid(label, axes)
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
                "position_jitter": jitter,
                "seed": seed_i,
            }
            if max_steps is not None:  # it decides results, unlike the other [execution] keys
                identity["max_steps"] = max_steps
            run_id = hashlib.sha256(_canonical(identity).encode()).hexdigest()[:16]
            if run_id in ids:
                raise _err(label, "axes", "two runs have the same parameters (repeated values "
                           "on an axis?); make every grid point distinct")
            ids.add(run_id)
            runs.append(RunSpec(
                index=index, point=point_index, repetition=rep, seed=seed_i, run_id=run_id,
                params=dict(point), overrides=run_overrides,
                position_jitter=(jitter[0], jitter[1], jitter[2]),
            ))
    return SweepSpec(
        name=name.strip(), description=description, source=label, base=raw["base"],
        base_kind=base_kind, base_ref=base_ref, base_text=base_text, seed=seed, strict=strict,
        overrides=overrides, axes=tuple(axes), repetitions=count,
        position_jitter=(jitter[0], jitter[1], jitter[2]), scheduler=scheduler, workers=workers,
        dashboard=dashboard, trajectories=trajectories, run_timeout=run_timeout,
        max_steps=max_steps,
        runs=tuple(runs), text=text,
    )


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (:class:`QuadmanipInputError` with one line if bad)."""
    p = Path(path)
    label = str(path)
    if not p.is_file():
        hint = "it is a directory" if p.is_dir() else "no such file"
        raise QuadmanipInputError(f"{label}: {hint}; give the path of a sweep .toml file")
    try:
        text = p.read_text("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise QuadmanipInputError(f"{label}: cannot be read ({exc})") from None
    return parse_sweep(text, label=label, directory=p.parent, default_name=p.stem)
