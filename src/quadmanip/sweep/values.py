"""Reading a sweep file's values: one-line errors, numbers, counts, nesting, sizes.

Everything here raises :class:`~quadmanip.errors.QuadmanipInputError` with one line that
names the file and the field (``sweep.toml: axes."graph.weight".range: …``); what the
user wrote is quoted with its control characters escaped (:func:`quadmanip.errors.one_line`).
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.scenario.limits import MAX_DEPTH, deepest
from quadmanip.scenario.limits import loads as bounded_loads

__all__ = [
    "MAX_DEPTH",
    "MAX_RUNS",
    "canonical_json",
    "check_count",
    "check_depth",
    "finite_number",
    "flatten_table",
    "is_number",
    "jsonable",
    "load_toml",
    "show_big",
    "show_value",
    "spec_error",
    "suggest_key",
]

#: Runs one sweep file may have: a bigger campaign is several sweep files (or folders).
MAX_RUNS = 100_000


def spec_error(label: str, where: str, problem: str) -> QuadmanipInputError:
    text = f"{label}: {where}: {problem}" if where else f"{label}: {problem}"
    return QuadmanipInputError(one_line(text))


def show_value(value: Any) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        text = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    elif isinstance(value, str):
        text = repr(value)
    elif isinstance(value, Mapping):
        text = "a table"
    else:
        text = json.dumps(jsonable(value))
    text = one_line(text)
    return text if len(text) <= 60 else text[:57] + "..."


def suggest_key(word: str, options: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, sorted(options), n=1, cutoff=0.6)
    if close:
        return f"did you mean '{close[0]}'?"
    return "valid keys: " + ", ".join(sorted(options))


def jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if hasattr(value, "isoformat"):
        return value.isoformat()
    return value


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and floats written by repr (exact), for hashing."""
    return json.dumps(jsonable(value), sort_keys=True, separators=(",", ":"), allow_nan=True)


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def finite_number(label: str, where: str, value: Any, what: str) -> float:
    if not is_number(value) or not math.isfinite(float(value)):
        raise spec_error(label, where, f"{what} must be a finite number, got {show_value(value)}")
    return float(value)


def check_count(
    label: str, where: str, value: Any, minimum: int = 1, maximum: int | None = None
) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise spec_error(label, where, f"must be an integer ≥ {minimum}, got {show_value(value)}")
    if maximum is not None and value > maximum:
        raise spec_error(label, where, f"must be at most {maximum}, got {show_big(value)}")
    return int(value)


def show_big(n: int) -> str:
    """An integer for a message: exact up to 15 digits, else its order of magnitude."""
    digits = str(n)
    return digits if len(digits) <= 15 else f"about 1e{len(digits) - 1}"


def _dotted(path: Iterable[Any]) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def flatten_table(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested TOML tables → dotted paths (``avoidance.safe_distance = 2`` written bare)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten_table(value, path))
        else:
            out[path] = value
    return out


def check_depth(label: str, raw: Any, where: str = "") -> None:
    """Refuse tables and arrays nested more than :data:`MAX_DEPTH` deep (no recursion)."""
    path = deepest(raw, MAX_DEPTH)
    if path is not None:
        shown = _dotted(path)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise spec_error(
            label,
            " ".join(x for x in (where, shown) if x),
            f"tables or arrays nested more than {MAX_DEPTH} deep; write the "
            'sweep with dotted keys ("graph.weight" = [...]), a few levels at most',
        )


def load_toml(label: str, text: str, where: str = "") -> dict[str, Any]:
    """TOML text as a table, refusing bad syntax and too deep nesting in one line.

    The nesting is found before the parser recurses (quadmanip.scenario.limits.loads, the
    scenario loader's own reader), then again after it ([a.a.a…] headers nest without
    brackets).
    """
    try:
        raw = bounded_loads(text, f"{label}: {where}" if where else label, lines=True)
    except tomllib.TOMLDecodeError as exc:
        raise spec_error(label, where, f"not valid TOML: {exc}; fix the syntax there") from None
    check_depth(label, raw, where)
    return raw


def check_finite(label: str, where: str, value: Any, computed: bool = False) -> None:
    """Refuse nan and inf anywhere in ``value``: no scenario field takes them.

    ``computed``: the values were made from the file's (a range, random draws), not written.
    """
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, Mapping):
            stack.extend(item.values())
        elif isinstance(item, list | tuple):
            stack.extend(item)
        elif isinstance(item, float) and not math.isfinite(item):
            if computed:
                raise spec_error(
                    label,
                    where,
                    f"gives {show_value(item)} (beyond floating point numbers); narrow it",
                )
            raise spec_error(
                label,
                where,
                f"holds {show_value(item)}; scenario fields take finite "
                "numbers only (TOML allows nan and inf, a scenario does not)",
            )


def check_control_characters(label: str, where: str, path: str) -> None:
    """A dotted path with a line break or another control character in it is refused."""
    if one_line(path) != path:
        raise spec_error(
            label,
            where,
            "the key holds a control character (a line break, tab, …); "
            'write the dotted path on one line, like "graph.weight"',
        )
