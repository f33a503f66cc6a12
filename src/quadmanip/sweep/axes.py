"""The ``[axes]`` of a sweep file: each swept path and its values, and the grid they span.

An axis is a list of values, ``{ values = [...] }``, ``{ range = [start, stop, num] }``
(linspace), ``{ logrange = [...] }`` (geomspace) or ``{ random = "uniform", … }`` (seeded
draws); ``also`` links more paths to the same value, ``zip`` pairs axes element by element.
The size of the sweep is counted from what the file says *before* any value is built, so a
grid of 10^12 runs is refused at once.
"""

from __future__ import annotations

import itertools
import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadmanip.sweep.values import (
    MAX_RUNS,
    canonical_json,
    check_control_characters,
    check_count,
    check_finite,
    finite_number,
    show_big,
    show_value,
    spec_error,
    suggest_key,
)

__all__ = ["AXIS_KEYS", "Axis", "check_size", "flatten_axes", "grid", "parse_axis"]

AXIS_KEYS = {
    "values",
    "range",
    "logrange",
    "random",
    "low",
    "high",
    "mean",
    "std",
    "count",
    "also",
    "zip",
}
_AXIS_KINDS = ("values", "range", "logrange", "random")
_RANDOM = ("uniform", "loguniform", "normal", "integers")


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


def flatten_axes(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables → dotted paths, but a table with axis keys (values, range, …) is a leaf."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping) and not (set(value) & AXIS_KEYS):
            out.update(flatten_axes(value, path))
        else:
            out[path] = value
    return out


# ----------------------------------------------------------------- size, before building
def _as_count(value: Any) -> int | None:
    """A count as written (1e308 included, to say how big it is); None if not one."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value if value > 0 else None
    if isinstance(value, float) and math.isfinite(value) and value.is_integer() and value > 0:
        return int(value)
    return None


def _axis_length(raw: Any) -> int | None:
    if isinstance(raw, list):
        return len(raw)
    if not isinstance(raw, Mapping):
        return None
    if isinstance(raw.get("values"), list):
        return len(raw["values"])
    for kind in ("range", "logrange"):
        spec = raw.get(kind)
        if isinstance(spec, list) and len(spec) == 3:
            return _as_count(spec[2])
    if "random" in raw:
        return _as_count(raw.get("count"))
    return None


def check_size(label: str, axes: Mapping[str, Any], repetitions: Any) -> None:
    """Refuse a sweep of more than :data:`MAX_RUNS` runs, counted from the file alone."""
    lengths: dict[str, int] = {}
    for path, raw in axes.items():
        n = _axis_length(raw)
        if n is None:
            continue  # malformed: parse_axis says how
        zip_label = raw.get("zip") if isinstance(raw, Mapping) else None
        key = f"zip:{zip_label}" if isinstance(zip_label, str) else f"axis:{path}"
        lengths.setdefault(key, n)  # a zip group has its first axis's length
    reps = _as_count(repetitions) or 1
    points = math.prod(lengths.values())
    total = points * reps
    if total <= MAX_RUNS:
        return
    factors = [show_big(n) for n in lengths.values()]
    shown = " × ".join(factors[:8]) + (" × …" if len(factors) > 8 else "")
    grid_text = f"{shown} grid points × " if factors else ""
    raise spec_error(
        label,
        "axes" if points > MAX_RUNS else "repetitions.count",
        f"the sweep would have {show_big(total)} runs ({grid_text}{show_big(reps)} "
        f"repetition{'s' if reps != 1 else ''}); at most {MAX_RUNS} runs per sweep: use fewer "
        "values or split it into several sweeps",
    )


# ----------------------------------------------------------------- one axis
def _axis_rng(seed: int, path: str) -> np.random.Generator:
    # Independent of the per-run seeds (a different entropy pool than SeedSequence(seed)).
    return np.random.default_rng(np.random.SeedSequence([seed, 0xA7E5, zlib.crc32(path.encode())]))


def _spaced(label: str, where: str, kind: str, raw: Any) -> list[Any]:
    spec = raw[kind]
    if not isinstance(spec, list) or len(spec) != 3:
        raise spec_error(
            label, f"{where}.{kind}", f"must be [start, stop, num], got {show_value(spec)}"
        )
    start = finite_number(label, f"{where}.{kind}", spec[0], "start")
    stop = finite_number(label, f"{where}.{kind}", spec[1], "stop")
    num = check_count(label, f"{where}.{kind}[2] (num)", spec[2], maximum=MAX_RUNS)
    if kind == "logrange" and (start <= 0 or stop <= 0):
        raise spec_error(label, f"{where}.logrange", "start and stop must be > 0")
    with np.errstate(all="ignore"):
        space = np.linspace if kind == "range" else np.geomspace
        return list(space(start, stop, num).tolist())


def _drawn(label: str, where: str, path: str, raw: Any, seed: int) -> list[Any]:
    dist = raw["random"]
    if dist not in _RANDOM:
        raise spec_error(
            label, f"{where}.random", f"must be one of {', '.join(_RANDOM)}, got {show_value(dist)}"
        )
    if "count" not in raw:
        raise spec_error(label, f"{where}.count", "is required for a random axis (how many draws)")
    count = check_count(label, f"{where}.count", raw["count"], maximum=MAX_RUNS)
    need = ("mean", "std") if dist == "normal" else ("low", "high")
    stray = set(raw) & {"low", "high", "mean", "std"} - set(need)
    if stray:
        raise spec_error(
            label,
            f"{where}.{sorted(stray)[0]}",
            f"does not apply to {dist}; use {' and '.join(need)}",
        )
    for k in need:
        if k not in raw:
            raise spec_error(label, f"{where}.{k}", f"is required for random = {dist!r}")
    a = finite_number(label, f"{where}.{need[0]}", raw[need[0]], need[0])
    b = finite_number(label, f"{where}.{need[1]}", raw[need[1]], need[1])
    if dist == "normal" and b < 0:
        raise spec_error(label, f"{where}.std", f"must be ≥ 0, got {b:g}")
    if dist != "normal" and b < a:
        raise spec_error(label, f"{where}.high", f"must be ≥ low ({a:g}), got {b:g}")
    if dist == "loguniform" and a <= 0:
        raise spec_error(label, f"{where}.low", "must be > 0 for loguniform")
    if dist == "integers" and (a != int(a) or b != int(b)):
        raise spec_error(label, where, "low and high must be integers for integers")
    rng = _axis_rng(seed, path)
    drawn: np.ndarray
    try:
        with np.errstate(all="ignore"):
            if dist == "normal":
                drawn = rng.normal(a, b, count)
            elif dist == "uniform":
                drawn = rng.uniform(a, b, count)
            elif dist == "loguniform":
                drawn = np.exp(rng.uniform(math.log(a), math.log(b), count))
            else:
                drawn = rng.integers(int(a), int(b), count, endpoint=True)
    except (OverflowError, ValueError):  # e.g. high - low beyond the largest float
        raise spec_error(
            label,
            where,
            f"cannot draw between {a:g} and {b:g} (too wide for floating point numbers); narrow it",
        ) from None
    return list(drawn.tolist())


def parse_axis(label: str, path: str, raw: Any, seed: int) -> Axis:
    """One ``[axes]`` entry → an :class:`Axis` (values built and checked)."""
    where = f'axes."{path}"'
    check_control_characters(label, where, path)
    if isinstance(raw, list):
        if not raw:
            raise spec_error(label, where, "has no values; give at least one, e.g. [0.25, 0.5]")
        raw = {"values": raw}
    if not isinstance(raw, Mapping):
        raise spec_error(
            label,
            where,
            f"expected a list of values or a table like {{ values = [...] }}, "
            f'{{ range = [start, stop, num] }} or {{ random = "uniform", low = .., high = .., '
            f"count = n }}; got {show_value(raw)}",
        )
    unknown = set(raw) - AXIS_KEYS
    if unknown:
        key = sorted(unknown)[0]
        raise spec_error(label, f"{where}.{key}", f"unknown key; {suggest_key(key, AXIS_KEYS)}")
    kinds = [k for k in _AXIS_KINDS if k in raw]
    if len(kinds) != 1:
        raise spec_error(
            label,
            where,
            "needs exactly one of values, range, logrange or random"
            + (f" (got {', '.join(kinds)})" if kinds else ""),
        )
    kind = kinds[0]
    also = raw.get("also", [])
    if isinstance(also, str):
        also = [also]
    if not isinstance(also, list) or not all(isinstance(a, str) and a.strip() for a in also):
        raise spec_error(
            label, f"{where}.also", f"must be a list of dotted paths, got {show_value(also)}"
        )
    for linked in also:
        check_control_characters(label, f'{where}.also "{linked}"', linked)
    zip_label = raw.get("zip")
    if zip_label is not None and (not isinstance(zip_label, str) or not zip_label.strip()):
        raise spec_error(
            label, f"{where}.zip", f"must be a non-empty label, got {show_value(zip_label)}"
        )
    random_keys = {"low", "high", "mean", "std", "count"}
    stray = set(raw) & random_keys - (random_keys if kind == "random" else set())
    if stray:
        raise spec_error(
            label, f"{where}.{sorted(stray)[0]}", f"only applies to random axes, not {kind}"
        )

    values: list[Any]
    if kind == "values":
        values = raw["values"]
        if not isinstance(values, list) or not values:
            raise spec_error(label, f"{where}.values", "must be a non-empty list, e.g. [0.25, 0.5]")
        check_finite(label, f"{where}.values", values)
    elif kind in ("range", "logrange"):
        values = _spaced(label, where, kind, raw)
    else:
        values = _drawn(label, where, path, raw, seed)
    if kind != "values":
        check_finite(label, f"{where}.{kind}", values, computed=True)  # linspace(-1e308, …)
    if kind != "random":
        _distinct(label, where, values)
    kind_label = f"random:{raw['random']}" if kind == "random" else kind
    return Axis(
        path=path,
        values=tuple(values),
        also=tuple(a.strip() for a in also),
        zip=zip_label,
        kind=kind_label,
    )


def _distinct(label: str, where: str, values: list[Any]) -> None:
    seen: set[str] = set()
    for value in values:
        text = canonical_json(value)
        if text in seen:
            raise spec_error(
                label,
                where,
                f"has the value {show_value(value)} more than once; "
                "every grid point must differ (use [repetitions] for repeats)",
            )
        seen.add(text)


# ----------------------------------------------------------------- the grid
def grid(label: str, axes: list[Axis]) -> list[dict[str, Any]]:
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
                raise spec_error(
                    label,
                    f'axes."{axis.path}"',
                    f"has {len(axis.values)} values but "
                    f'axes."{group[0].path}" ({n}) shares zip = "{axis.zip}"; zipped axes need '
                    "equal lengths",
                )
        factors.append(
            [{p: axis.values[k] for axis in group for p in axis.paths} for k in range(n)]
        )
    points = []
    for combo in itertools.product(*factors):
        point: dict[str, Any] = {}
        for part in combo:
            point.update(part)
        points.append(point)
    return points
