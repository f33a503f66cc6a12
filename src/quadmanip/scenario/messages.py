"""Scenario errors as one line, and walking the schema's types by dotted path.

:class:`ScenarioError` is what every check raises: a dotted field path and a detail
"<what is wrong>; <what would be right>"; the loader adds the file and the line.
"""

from __future__ import annotations

import difflib
import math
import types
from collections.abc import Iterable
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.scenario.schema import Scenario

Loc = tuple[str | int, ...]
_one_line = one_line


class ScenarioError(QuadmanipInputError):
    """One problem with one field of a scenario: ``path`` (dotted) and ``detail``.

    ``detail`` reads "<what is wrong>; <what would be right>". :func:`load_scenario` adds
    the file name and the line of the field when it knows them.
    """

    def __init__(
        self,
        path: str,
        detail: str,
        *,
        file: str | None = None,
        line: int | None = None,
        override: bool = False,
    ) -> None:
        self.path = path
        self.detail = detail
        self.file = file
        self.line = line
        self.override = override
        super().__init__(_format(file, path, line, override, detail))


# --------------------------------------------------------------------------- messages
def _format(
    file: str | None, path: str | None, line: int | None, override: bool, detail: str
) -> str:
    where = []
    if path:
        where.append(path)
    if override:
        where.append("(override)")
    elif line is not None:
        where.append(f"(line {line})")
    head = ": ".join(x for x in (file, " ".join(where)) if x)
    return _one_line(f"{head}: {detail}" if head else detail)


def show_value(value: Any, limit: int = 60) -> str:
    """A value as the user wrote it in TOML, shortened."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = repr(value)
    elif isinstance(value, dict):
        text = "a table"
    elif isinstance(value, float):
        if math.isnan(value):
            text = "nan"
        else:
            text = {math.inf: "inf", -math.inf: "-inf"}.get(value, f"{value:g}")
    elif hasattr(value, "isoformat"):
        text = f"a date/time ({value.isoformat()})"
    else:
        text = repr(value)
    text = _one_line(text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def suggest_key(word: str, options: Iterable[str]) -> str:
    options = sorted(options)
    close = difflib.get_close_matches(str(word), options, n=1, cutoff=0.6)
    if close:
        return f"did you mean '{close[0]}'?"
    homes = _homes_of(str(word))
    if homes:
        return f"'{word}' belongs in {' or '.join(homes)}; move it there"
    return "valid keys here: " + ", ".join(options)


def _homes_of(key: str) -> list[str]:
    """The tables of the schema that do have a field called ``key``."""
    homes = []
    stack: list[tuple[Loc, type[BaseModel], bool]] = [((), Scenario, False)]
    while stack:
        loc, model, in_list = stack.pop()
        if key in model.model_fields:
            if not loc:
                homes.append("the top level")
            else:
                homes.append(f"[[{dotted_path(loc)}]]" if in_list else f"[{dotted_path(loc)}]")
        for name, field in model.model_fields.items():
            tp = unwrap_type(field.annotation)
            if is_model_type(tp):
                stack.append((loc + (name,), tp, False))
            elif get_origin(tp) is list and is_model_type(unwrap_type(get_args(tp)[0])):
                stack.append((loc + (name,), unwrap_type(get_args(tp)[0]), True))
    return sorted(set(homes))


def dotted_path(loc: Iterable[str | int]) -> str:
    return ".".join(str(p) for p in loc)


def parse_loc(path: str) -> Loc:
    return tuple(int(p) if p.isdigit() else p for p in path.split(".") if p != "")


# --------------------------------------------------------------------------- schema walking
def unwrap_type(tp: Any) -> Any:
    """Strip Annotated[...] and Optional[...] from a type."""
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            tp = get_args(tp)[0]
            continue
        if origin is Union or origin is types.UnionType:
            args = [a for a in get_args(tp) if a is not type(None)]
            if len(args) == 1:
                tp = args[0]
                continue
        return tp


def is_model_type(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def is_sequence_type(tp: Any) -> bool:
    return get_origin(tp) in (list, tuple)


def tuple_length(tp: Any) -> int | None:
    """The fixed length of tuple[X, X, X], or None for anything else."""
    if get_origin(tp) is tuple:
        args = get_args(tp)
        if not (len(args) == 2 and args[1] is Ellipsis):
            return len(args)
    return None


def child_type(tp: Any, part: str | int) -> Any | None:
    tp = unwrap_type(tp)
    if is_model_type(tp):
        field = tp.model_fields.get(part) if isinstance(part, str) else None
        return None if field is None else field.annotation
    origin = get_origin(tp)
    if origin is list:
        return get_args(tp)[0]
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
        if isinstance(part, int) and 0 <= part < len(args):
            return args[part]
    return None


def type_at(loc: Loc) -> Any | None:
    tp: Any = Scenario
    for part in loc:
        tp = child_type(tp, part)
        if tp is None:
            return None
    return tp


def value_at(raw: Any, loc: Loc) -> Any:
    for part in loc:
        if isinstance(raw, dict) and part in raw:
            raw = raw[part]
        elif isinstance(raw, list) and isinstance(part, int) and 0 <= part < len(raw):
            raw = raw[part]
        else:
            return None
    return raw


def table_name(loc: Loc) -> str:
    return f"[{dotted_path(loc)}]" if loc else "the top level"
