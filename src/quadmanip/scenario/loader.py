"""Read a scenario from TOML, apply sweep overrides, and check it field by field.

:func:`load_scenario` takes a built-in name (``builtin/*.toml``) or a path. The file is
parsed with :mod:`tomllib` (data only: nothing in it is ever executed), dotted-path
overrides are applied to the raw tables, the result is validated against the typed
:class:`~quadmanip.scenario.schema.Scenario`, and :func:`validate_scenario` runs the
checks that need more than one field (the robot's joint count, hover thrust, the graph,
the avoidance radii, the starting positions, the theorems' gain conditions).

Every problem raises :class:`~quadmanip.errors.QuadmanipInputError` with one line::

    <file>: <toml.path> (line N): <what is wrong>; <what would be right>
"""

from __future__ import annotations

import copy
import difflib
import math
import re
import tomllib
import types
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
from pydantic import BaseModel, ValidationError

from quadmanip.errors import ModelError, QuadmanipInputError, TheoremConditionWarning
from quadmanip.scenario.schema import GraphConfig, Scenario

__all__ = [
    "ScenarioError",
    "apply_overrides",
    "list_builtin",
    "load_scenario",
    "validate_scenario",
]

_BUILTIN_PACKAGE = "quadmanip.scenario"
_BUILTIN_DIR = "builtin"
#: From this many agents the start and graph checks use a k-d tree and sparse graphs.
_SPARSE_CHECK_MIN = 256
_DEFAULT_JOINT_GAINS = {"k_alpha1": 5.0, "k_alpha2": 2.0, "lambda_alpha": 10.0}

Loc = tuple[str | int, ...]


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
_LINE_BREAKS = {
    "\n": "\\n", "\r": "\\r", "\v": "\\v", "\f": "\\f", "\x1c": "\\x1c", "\x1d": "\\x1d",
    "\x1e": "\\x1e", "\x85": "\\x85", "\u2028": "\\u2028", "\u2029": "\\u2029",
}


def _one_line(text: str) -> str:
    return "".join(_LINE_BREAKS.get(ch, ch) for ch in text)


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


def _show(value: Any, limit: int = 60) -> str:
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


def _suggest(word: str, options: Iterable[str]) -> str:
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
                homes.append(f"[[{_dotted(loc)}]]" if in_list else f"[{_dotted(loc)}]")
        for name, field in model.model_fields.items():
            tp = _unwrap(field.annotation)
            if _is_model(tp):
                stack.append((loc + (name,), tp, False))
            elif get_origin(tp) is list and _is_model(_unwrap(get_args(tp)[0])):
                stack.append((loc + (name,), _unwrap(get_args(tp)[0]), True))
    return sorted(set(homes))


def _dotted(loc: Iterable[str | int]) -> str:
    return ".".join(str(p) for p in loc)


def _loc(path: str) -> Loc:
    return tuple(int(p) if p.isdigit() else p for p in path.split(".") if p != "")


# --------------------------------------------------------------------------- schema walking
def _unwrap(tp: Any) -> Any:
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


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _is_sequence(tp: Any) -> bool:
    return get_origin(tp) in (list, tuple)


def _tuple_length(tp: Any) -> int | None:
    """The fixed length of tuple[X, X, X], or None for anything else."""
    if get_origin(tp) is tuple:
        args = get_args(tp)
        if not (len(args) == 2 and args[1] is Ellipsis):
            return len(args)
    return None


def _child_type(tp: Any, part: str | int) -> Any | None:
    tp = _unwrap(tp)
    if _is_model(tp):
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


def _type_at(loc: Loc) -> Any | None:
    tp: Any = Scenario
    for part in loc:
        tp = _child_type(tp, part)
        if tp is None:
            return None
    return tp


def _value_at(raw: Any, loc: Loc) -> Any:
    for part in loc:
        if isinstance(raw, dict) and part in raw:
            raw = raw[part]
        elif isinstance(raw, list) and isinstance(part, int) and 0 <= part < len(raw):
            raw = raw[part]
        else:
            return None
    return raw


def _table_name(loc: Loc) -> str:
    return f"[{_dotted(loc)}]" if loc else "the top level"


# --------------------------------------------------------------------------- hints
_HINTS = {
    "duration": "give the run length in s, e.g. duration = 60.0",
    "name": 'give a short name, e.g. name = "my-run"',
    "seed": "give an integer, e.g. seed = 0",
    "control.rate": "give the controller's sampling rate in Hz (> 0), or leave rate out "
    "for the continuous closed loop",
    "control.filter_time_constant": "give a time constant in s, e.g. 0.05",
    "output.sample_dt": "give a logging period in s (> 0), e.g. sample_dt = 0.02",
    "avoidance.detection_radius": "give the detection radius R in m, larger than "
    "safe_distance, e.g. 8.0",
    "avoidance.safe_distance": "give the safe distance r in m, 0 < r < detection_radius, "
    "e.g. 2.0",
    "agents": "give one [[agents]] table per robot, each with position = [x, y, z]",
    "agents.position": "give [x, y, z] in m, e.g. [0.0, 0.0, 5.0]",
    "agents.offset": "give the formation offset δ_i as [x, y, z] in m",
    "agents.euler": "give [roll, pitch, yaw] in rad",
    "agents.velocity": "give [vx, vy, vz] in m/s",
    "agents.joints": "give one angle in rad per joint",
    "agents.joint_target": "give one angle in rad per joint",
    "robot.preset": "choose 'paper', 'physical' or 'three-joint'",
    "robot.thrust_min": "give the per-rotor lower thrust limit in N",
    "robot.thrust_max": "give the per-rotor upper thrust limit in N",
    "robot.joint_torque_limit": "give the |u_α| bound in N·m (> 0)",
    "graph.weight": "give the edge weight a_ij (> 0), e.g. 0.5 (errata 12)",
    "graph.k": "give the number of neighbours, an integer >= 1",
    "graph.adjacency": "give an n x n matrix of non-negative weights, one row per agent",
    "solver.rtol": "give a relative tolerance > 0, e.g. 1e-6",
    "solver.atol": "give an absolute tolerance > 0, e.g. 1e-8",
    "solver.max_step": "give the largest step in s (> 0), e.g. 0.05",
    "solver.dt": "give the fixed plant step in s (> 0), e.g. 1e-3",
    "joint_reference.ramp_duration": "give the ramp length in s (> 0), e.g. 5.0",
    "joint_reference.switch_time": "give the time in s (>= 0) when α_d switches on",
    "control.consensus_soft_start": "give the soft-start time in s (>= 0; 0 = the paper's step)",
}


def _hint(loc: Loc, default: str) -> str:
    names = [p for p in loc if isinstance(p, str)]
    if names and names[0] == "velocity_graph":
        names[0] = "graph"
    return _HINTS.get(".".join(names), default)


# --------------------------------------------------------------------------- pydantic errors
def _problem_from_pydantic(err: Mapping[str, Any], raw: dict) -> ScenarioError:
    """Turn pydantic's first error into a one-line :class:`ScenarioError`."""
    loc: Loc = tuple(err.get("loc", ()))
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    value = err.get("input")
    tp = _unwrap(_type_at(loc)) if loc else Scenario

    if kind == "extra_forbidden":
        parent = _unwrap(_type_at(loc[:-1])) if len(loc) > 1 else Scenario
        options = parent.model_fields.keys() if _is_model(parent) else ()
        what = "table" if isinstance(value, dict) else "key"
        where = f" in {_table_name(loc[:-1])}" if len(loc) > 1 else ""
        return ScenarioError(
            _dotted(loc), f"unknown {what} '{loc[-1]}'{where}; {_suggest(str(loc[-1]), options)}"
        )
    if kind == "missing":
        if loc and isinstance(loc[-1], int):  # a short fixed-length tuple
            parent_loc = loc[:-1]
            n = _tuple_length(_unwrap(_type_at(parent_loc)))
            got = _value_at(raw, parent_loc)
            count = len(got) if isinstance(got, list) else loc[-1]
            return ScenarioError(
                _dotted(parent_loc),
                f"expected {n} numbers, got {count}; {_hint(parent_loc, f'give {n} numbers')}",
            )
        key = loc[-1] if loc else "?"
        where = _table_name(loc[:-1])
        if _is_model(tp):
            return ScenarioError(
                _dotted(loc),
                f"required table [{_dotted(loc)}] is missing; add it "
                f"(it needs: {', '.join(_required(tp)) or 'nothing'})",
            )
        return ScenarioError(
            _dotted(loc),
            f"required key '{key}' is missing in {where}; {_hint(loc, f'add {key} = ...')}",
        )
    if kind in ("too_short", "too_long"):
        n = _tuple_length(tp)
        actual = ctx.get("actual_length", "?")
        if n is not None:
            return ScenarioError(
                _dotted(loc), f"expected {n} numbers, got {actual}; {_hint(loc, f'give {n}')}"
            )
        bound = ctx.get("min_length" if kind == "too_short" else "max_length")
        need = "at least" if kind == "too_short" else "at most"
        return ScenarioError(
            _dotted(loc),
            f"needs {need} {bound} entries, got {actual}; {_hint(loc, 'fix the list')}",
        )
    numbers = {
        "greater_than": ("must be greater than", "gt"),
        "greater_than_equal": ("must be at least", "ge"),
        "less_than": ("must be less than", "lt"),
        "less_than_equal": ("must be at most", "le"),
    }
    if kind in numbers:
        words, key = numbers[kind]
        bound = ctx.get(key)
        bound_s = f"{bound:g}" if isinstance(bound, int | float) else str(bound)
        return ScenarioError(
            _dotted(loc),
            f"{words} {bound_s}, got {_show(value)}; {_hint(loc, f'use a number {key} {bound_s}')}",
        )
    if kind == "finite_number":
        return ScenarioError(
            _dotted(loc),
            f"must be a finite number, got {_show(value)} (TOML allows nan and inf, "
            f"a scenario does not); {_hint(loc, 'give a finite number')}",
        )
    if kind.startswith("float_") or kind in ("int_type", "int_parsing", "int_from_float"):
        expected = "a whole number" if kind.startswith("int") else "a number"
        fix = _hint(loc, f"write {expected} without quotes")
        return ScenarioError(_dotted(loc), f"expected {expected}, got {_show(value)}; {fix}")
    if kind.startswith("bool_"):
        return ScenarioError(
            _dotted(loc), f"expected true or false, got {_show(value)}; write true or false"
        )
    if kind.startswith("string_"):
        return ScenarioError(
            _dotted(loc),
            f"expected a string, got {_show(value)}; {_hint(loc, 'write it in double quotes')}",
        )
    if kind == "literal_error":
        choices = [a for a in get_args(tp)] if get_origin(tp) is Literal else []
        fix = f"choose one of {ctx.get('expected', choices)}"
        close = difflib.get_close_matches(str(value), [str(c) for c in choices], n=1, cutoff=0.6)
        if close:
            fix = f"did you mean '{close[0]}'? ({fix})"
        return ScenarioError(_dotted(loc), f"unknown choice {_show(value)}; {fix}")
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return ScenarioError(
            _dotted(loc),
            f"expected a table, got {_show(value)}; write it as a [{_dotted(loc)}] section "
            "or an inline table {key = value, ...}",
        )
    if kind in ("list_type", "tuple_type", "iterable_type"):
        inner = _unwrap(_child_type(tp, 0)) if tp is not None else None
        if _is_model(inner):
            fix = f"write one [[{_dotted(loc)}]] section per entry"
        else:
            fix = _hint(loc, "write a list in brackets, e.g. [1.0, 2.0]")
        return ScenarioError(_dotted(loc), f"expected a list, got {_show(value)}; {fix}")
    if kind == "value_error":
        msg = str(err.get("msg", "")).removeprefix("Value error, ")
        return ScenarioError(_dotted(loc), f"{msg}; {_hint(loc, 'fix the value')}")
    msg = str(err.get("msg", "invalid value"))
    msg = msg[:1].lower() + msg[1:]
    return ScenarioError(_dotted(loc), f"{msg}, got {_show(value)}; {_hint(loc, 'fix the value')}")


def _required(model: type[BaseModel]) -> list[str]:
    return [name for name, f in model.model_fields.items() if f.is_required()]


def _check_plain_types(value: Any, tp: Any, loc: Loc) -> None:
    """Reject what pydantic's lax mode would coerce: "5" or true for a number, 1 for a bool."""
    if value is None:
        return
    tp = _unwrap(tp)
    if _is_model(tp):
        if isinstance(value, dict):
            for key, sub in value.items():
                field = tp.model_fields.get(key)
                if field is not None:
                    _check_plain_types(sub, field.annotation, loc + (key,))
        return
    if _is_sequence(tp):
        if isinstance(value, list | tuple):
            for i, sub in enumerate(value):
                child = _child_type(tp, i)
                if child is not None:
                    _check_plain_types(sub, child, loc + (i,))
        return
    if tp is float or tp is int:
        if isinstance(value, bool) or not isinstance(value, int | float):
            expected = "a number" if tp is float else "a whole number"
            raise ScenarioError(
                _dotted(loc),
                f"expected {expected}, got {_show(value)}; "
                f"{_hint(loc, f'write {expected} without quotes')}",
            )
    elif tp is bool and not isinstance(value, bool):
        raise ScenarioError(
            _dotted(loc), f"expected true or false, got {_show(value)}; write true or false"
        )


def _validate_schema(raw: dict) -> Scenario:
    try:
        scn = Scenario.model_validate(raw)
    except ValidationError as exc:
        # A misspelt key shows up twice (unknown, and the real one missing): name the typo.
        errors = sorted(exc.errors(), key=lambda e: e.get("type") != "extra_forbidden")
        raise _problem_from_pydantic(errors[0] if errors else {}, raw) from None
    _check_plain_types(raw, Scenario, ())
    return scn


# --------------------------------------------------------------------------- overrides
def _plain(value: Any) -> Any:
    """numpy scalars/arrays and tuples → plain Python, as TOML would have given."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def apply_overrides(raw: dict, overrides: Mapping[str, Any] | None) -> dict:
    """A copy of ``raw`` with each dotted path of ``overrides`` set to its value.

    Paths follow the schema (``"graph.weight"``, ``"agents.0.position"``, ``"duration"``);
    list indices must exist. Missing tables on the way are created. An unknown path raises
    :class:`ScenarioError` naming it (with the nearest valid key).
    """
    out = copy.deepcopy(raw)
    for key, value in (overrides or {}).items():
        _set_path(out, key, _plain(value))
    return out


def _set_path(root: dict, key: Any, value: Any) -> None:
    if not isinstance(key, str) or not key.strip() or any(p == "" for p in key.split(".")):
        raise ScenarioError(
            str(key), "is not a dotted key path; write it like 'graph.weight' or "
            "'agents.0.position'", override=True,
        )
    parts = [p.strip() for p in key.split(".")]
    container: Any = root
    tp: Any = Scenario
    walked: list[str] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        here = _dotted(walked) or "the top level"
        utp = _unwrap(tp)
        if _is_model(utp):
            fields = utp.model_fields
            if part not in fields:
                where = f" in [{_dotted(walked)}]" if walked else ""
                raise ScenarioError(
                    key, f"unknown key '{part}'{where}; {_suggest(part, fields)}", override=True
                )
            if not isinstance(container, dict):
                raise ScenarioError(
                    key, f"'{here}' is not a table in the scenario (it is {_show(container)}); "
                    f"override '{here}' as a whole", override=True,
                )
            child = fields[part].annotation
            if last:
                container[part] = value
                return
            if container.get(part) is None:
                if _is_model(_unwrap(child)):
                    container[part] = {}
                elif isinstance(fields[part].default, list | tuple):
                    container[part] = list(fields[part].default)
                else:
                    raise ScenarioError(
                        key, f"'{_dotted([*walked, part])}' is not set in the scenario, so it "
                        "has no entries to index; override it as a whole", override=True,
                    )
            container = container[part]
            tp = child
        elif _is_sequence(utp):
            if not isinstance(container, list):
                raise ScenarioError(
                    key, f"'{here}' is not a list in the scenario (it is {_show(container)}); "
                    f"override '{here}' as a whole", override=True,
                )
            n = len(container)
            if not part.isdigit():
                raise ScenarioError(
                    key, f"'{part}' is not a list index for '{here}'; use an integer "
                    f"0..{n - 1}", override=True,
                )
            index = int(part)
            if index >= n:
                raise ScenarioError(
                    key, f"index {index} is out of range: '{here}' has {n} entries; "
                    f"use 0..{n - 1}", override=True,
                )
            child = _child_type(utp, index)
            if last:
                container[index] = value
                return
            if child is None:
                raise ScenarioError(key, f"'{here}' has no entry {index}", override=True)
            container = container[index]
            tp = child
        else:
            raise ScenarioError(
                key, f"'{here}' is a single value, not a table or list; stop the path at "
                f"'{here}'", override=True,
            )
        walked.append(part)


# --------------------------------------------------------------------------- line locator
_KEY_PART = r'(?:[A-Za-z0-9_-]+|"(?:\\.|[^"\\])*"|\'[^\']*\')'
_KEY_RE = re.compile(rf"^\s*({_KEY_PART}(?:\s*\.\s*{_KEY_PART})*)\s*=")
_HEADER_RE = re.compile(
    rf"^\s*(\[\[?)\s*({_KEY_PART}(?:\s*\.\s*{_KEY_PART})*)\s*(\]\]?)\s*(?:#.*)?$"
)
_PART_RE = re.compile(_KEY_PART)
_STRING_RE = re.compile(r'"(?:\\.|[^"\\])*"|\'[^\']*\'')


def _key_parts(text: str) -> list[str]:
    out = []
    for m in _PART_RE.finditer(text):
        p = m.group(0)
        out.append(p[1:-1] if p[:1] in "\"'" else p)
    return out


def _depth_change(text: str) -> int:
    text = _STRING_RE.sub("", text).split("#", 1)[0]
    return text.count("[") + text.count("{") - text.count("]") - text.count("}")


def _line_index(text: str) -> dict[tuple, int]:
    """Map every table header and key path in a TOML text to its first line (best effort)."""
    lines: dict[tuple, int] = {}
    arrays: dict[tuple, int] = {}
    current: tuple = ()
    depth = 0
    in_string: str | None = None
    for number, line in enumerate(text.splitlines(), start=1):
        if in_string is not None:
            if line.count(in_string) % 2 == 1:
                in_string = None
            continue
        if depth > 0:
            depth = max(0, depth + _depth_change(line))
            continue
        header = _HEADER_RE.match(line)
        if header and (header.group(1) == "[[") == (header.group(3) == "]]"):
            resolved: tuple = ()
            for part in _key_parts(header.group(2)):
                resolved = resolved + (part,)
                if resolved in arrays and not (
                    header.group(1) == "[[" and len(resolved) == len(_key_parts(header.group(2)))
                ):
                    resolved = resolved + (arrays[resolved] - 1,)
                lines.setdefault(resolved, number)
            if header.group(1) == "[[":
                k = arrays.get(resolved, 0)
                arrays[resolved] = k + 1
                resolved = resolved + (k,)
                lines.setdefault(resolved, number)
            current = resolved
            continue
        key = _KEY_RE.match(line)
        if key:
            path = current
            for part in _key_parts(key.group(1)):
                path = path + (part,)
                lines.setdefault(path, number)
            rest = line[key.end():]
            for quote in ('"""', "'''"):
                if rest.count(quote) % 2 == 1:
                    in_string = quote
                    break
            if in_string is None:
                depth = max(0, _depth_change(rest))
    return lines


def _locate(text: str | None, loc: Loc) -> int | None:
    """The line of the longest prefix of ``loc`` found in the TOML text."""
    if not text:
        return None
    try:
        index = _line_index(text)
    except Exception:  # the locator is a nicety; never let it hide the real error
        return None
    for cut in range(len(loc), 0, -1):
        line = index.get(tuple(loc[:cut]))
        if line is not None:
            return line
    return None


def _is_overridden(loc: Loc, overrides: Mapping[str, Any] | None) -> bool:
    for key in overrides or {}:
        if not isinstance(key, str):
            continue
        oloc = _loc(key.strip())
        n = min(len(oloc), len(loc))
        if n and tuple(oloc[:n]) == tuple(loc[:n]):
            return True
    return False


# --------------------------------------------------------------------------- files
def _builtin_dir() -> Any:
    return resources.files(_BUILTIN_PACKAGE).joinpath(_BUILTIN_DIR)


def _builtin_names() -> list[str]:
    try:
        entries = list(_builtin_dir().iterdir())
    except (FileNotFoundError, NotADirectoryError):  # pragma: no cover - broken install
        return []
    return sorted(e.name[: -len(".toml")] for e in entries if e.name.endswith(".toml"))


def list_builtin() -> list[tuple[str, str]]:
    """The built-in scenarios as (name, one-line description), sorted by name."""
    out = []
    for name in _builtin_names():
        try:
            raw = tomllib.loads(_builtin_dir().joinpath(f"{name}.toml").read_text("utf-8"))
            description = str(raw.get("description", "")).strip().splitlines()
        except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):  # pragma: no cover
            description = []
        out.append((name, description[0] if description else ""))
    from quadmanip.scenario.generated import GENERATED

    out += [(name, description) for name, (_, description) in GENERATED.items()]
    return sorted(out)


def _read_source(name_or_path: str | Path) -> tuple[str, str]:
    """(label for messages, TOML text) of a built-in name or a file path."""
    if isinstance(name_or_path, str):
        names = _builtin_names()
        if name_or_path in names:
            resource = _builtin_dir().joinpath(f"{name_or_path}.toml")
            return f"builtin/{name_or_path}.toml", resource.read_text("utf-8")
    try:
        path = Path(name_or_path)
    except TypeError:
        raise QuadmanipInputError(
            f"scenario: expected a built-in name or a path, got {_show(name_or_path)}; "
            f"use one of {', '.join(_builtin_names())} or a .toml file"
        ) from None
    label = str(path)
    if not path.exists():
        plain_name = isinstance(name_or_path, str) and "/" not in name_or_path and (
            "\\" not in name_or_path
        ) and path.suffix == ""
        if plain_name:
            close = difflib.get_close_matches(str(name_or_path), _builtin_names(), n=1)
            fix = f"did you mean '{close[0]}'?" if close else (
                f"use one of {', '.join(_builtin_names())} or a path to a .toml file"
            )
            raise QuadmanipInputError(
                _one_line(f"{label}: no such built-in scenario or file; {fix}")
            )
        raise QuadmanipInputError(
            _one_line(
                f"{label}: no such file; give the path of an existing .toml file or one of "
                f"the built-in names ({', '.join(_builtin_names())})"
            )
        )
    if path.is_dir():
        raise QuadmanipInputError(
            _one_line(f"{label}: is a directory, not a file; give the path of a .toml file in it")
        )
    if not path.is_file():
        raise QuadmanipInputError(
            _one_line(f"{label}: is not a regular file; give the path of a .toml file")
        )
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise QuadmanipInputError(
            _one_line(f"{label}: cannot be read ({exc.strerror or exc}); check its permissions")
        ) from None
    try:
        return label, data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise QuadmanipInputError(
            _one_line(
                f"{label}: (line {line}): not UTF-8 text (byte 0x{data[exc.start]:02x}), so not "
                "TOML; save the file as UTF-8"
            )
        ) from None


def _parse(label: str, text: str) -> dict:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"line (\d+)", str(exc))
        line = int(found.group(1)) if found else max(1, len(text.splitlines()))
        where = f" (line {line})"
        raise QuadmanipInputError(
            _one_line(
                f"{label}:{where}: not valid TOML: {exc}; fix the syntax there "
                '(key = value, strings in double quotes, [table] headers)'
            )
        ) from None
    if not raw:
        raise QuadmanipInputError(
            f"{label}: the file is empty (no settings); a scenario needs at least name, "
            "duration, one [[agents]] table with a position and an [avoidance] table"
        )
    return raw


def load_scenario(
    name_or_path: str | Path,
    overrides: Mapping[str, Any] | None = None,
    strict: bool = False,
    agents: int | None = None,
) -> Scenario:
    """Load a built-in scenario by name, or a TOML file, and validate it completely.

    ``overrides`` maps dotted paths to values (``{"graph.weight": 1.0,
    "agents.0.position": [0, 0, 5]}``), applied before validation. ``strict=True`` (or
    ``robot.strict = true``) makes the paper preset's impossible inertia an error.
    ``agents`` sizes a generated built-in (``swarm``, see
    :mod:`quadmanip.scenario.generated`); other scenarios list their agents themselves.
    Raises :class:`~quadmanip.errors.QuadmanipInputError` with a one-line message.
    """
    from quadmanip.scenario.generated import GENERATED

    text: str | None
    if isinstance(name_or_path, str) and name_or_path in GENERATED:
        generate = GENERATED[name_or_path][0]
        raw = generate(agents) if agents is not None else generate()
        label = f"builtin/{name_or_path} (generated, {len(raw['agents'])} agents)"
        text = None
    else:
        if agents is not None:
            raise QuadmanipInputError(
                f"--agents: only generated scenarios ({', '.join(GENERATED)}) take a size; "
                f"{name_or_path} lists its agents itself"
            )
        label, text = _read_source(name_or_path)
        raw = _parse(label, text)
    try:
        raw = apply_overrides(raw, overrides)
    except ScenarioError as exc:
        raise ScenarioError(exc.path, exc.detail, file=label, override=True) from None
    try:
        scn = _validate_schema(raw)
        return validate_scenario(scn, strict=strict)
    except ScenarioError as exc:
        loc = _loc(exc.path)
        if _is_overridden(loc, overrides):
            raise ScenarioError(exc.path, exc.detail, file=label, override=True) from None
        line = _locate(text, loc)
        raise ScenarioError(exc.path, exc.detail, file=label, line=line) from None
    except QuadmanipInputError as exc:
        raise QuadmanipInputError(_one_line(f"{label}: {exc}")) from None


# --------------------------------------------------------------------------- cross-field checks
def validate_scenario(scn: Scenario, strict: bool = False) -> Scenario:
    """Check what no single field can: robot, gains, hover, radii, starts, graphs, timing.

    Returns the scenario, or a copy with per-joint gain defaults filled in for arms with
    other than two joints. Raises :class:`ScenarioError` (a QuadmanipInputError) on the
    first problem; warns :class:`~quadmanip.errors.TheoremConditionWarning` for gains that
    break Theorem 4.4's condition.
    """
    spec = _robot_spec(scn, strict or scn.robot.strict)
    n_joints = spec.n_joints
    gains = _joint_gains(scn, n_joints, spec.name)
    _check_theorem_gains(gains)
    _check_hover(scn, spec)
    _check_avoidance(scn)
    _check_agents(scn, n_joints, spec.name)
    _check_graph(scn, "graph", scn.graph)
    if scn.velocity_graph is not None:
        _check_graph(scn, "velocity_graph", scn.velocity_graph)
    _check_timing(scn)
    if gains is not scn.gains:
        return scn.model_copy(update={"gains": gains})
    return scn


def _robot_spec(scn: Scenario, strict: bool) -> Any:
    from quadmanip.model import presets  # lazy: the spec only, never the CasADi model

    robot = scn.robot
    spec: Any
    try:
        if robot.preset == "paper":
            spec = presets.paper_spec(component=robot.component, strict=strict)
        elif robot.preset == "physical":
            spec = presets.physical_spec(component=robot.component)
        else:
            spec = presets.three_joint_spec(component=robot.component)
    except ModelError as exc:
        field, _, detail = str(exc).partition(": ")
        fix = (
            "use preset = 'physical' for a real airframe, or drop strict to reproduce the paper"
            if "inertia" in field
            else "choose another preset"
        )
        raise ScenarioError(
            f"robot.{field}" if detail else "robot",
            f"the '{robot.preset}' preset's {field} {detail or exc}; {fix}",
        ) from None
    if robot.thrust_min is not None or robot.thrust_max is not None:
        lo = robot.thrust_min if robot.thrust_min is not None else spec.quadrotor.thrust_min
        hi = robot.thrust_max if robot.thrust_max is not None else spec.quadrotor.thrust_max
        try:
            quad = replace(spec.quadrotor, thrust_min=lo, thrust_max=hi)
        except ModelError as exc:
            field = "robot.thrust_min" if robot.thrust_min is not None else "robot.thrust_max"
            detail = str(exc).partition(": ")[2] or str(exc)
            raise ScenarioError(
                field, f"{detail} (per-rotor limits in N); give thrust_min < thrust_max"
            ) from None
        spec = _SpecView(spec, quad)
    return spec


class _SpecView:
    """A spec with other rotor limits, without rebuilding (and re-warning about) the spec."""

    def __init__(self, spec: Any, quadrotor: Any) -> None:
        self.quadrotor = quadrotor
        self.n_joints = spec.n_joints
        self.total_mass = spec.total_mass
        self.gravity = spec.gravity
        self.name = spec.name


def _joint_gains(scn: Scenario, n_joints: int, robot_name: str) -> Any:
    gains = scn.gains
    given = gains.model_fields_set
    update: dict[str, list[float]] = {}
    for name, default in _DEFAULT_JOINT_GAINS.items():
        values = getattr(gains, name)
        if len(values) == n_joints:
            continue
        if name in given:
            example = ", ".join(f"{default:g}" for _ in range(n_joints))
            raise ScenarioError(
                f"gains.{name}",
                f"has {len(values)} entries but the '{robot_name}' arm has {n_joints} joints; "
                f"give one per joint, e.g. {name} = [{example}]",
            )
        update[name] = [default] * n_joints
    return gains.model_copy(update=update) if update else gains


def _check_theorem_gains(gains: Any) -> None:
    for j, (k1, k2) in enumerate(zip(gains.k_alpha1, gains.k_alpha2, strict=True)):
        if k1 - 2.0 * k2 <= 0.0:
            warnings.warn(
                f"gains.k_alpha1/k_alpha2: joint {j} has K¹_α − 2K²_α = {k1:g} − 2·{k2:g} = "
                f"{k1 - 2.0 * k2:g} ≤ 0, breaking Theorem 4.4's condition K¹_α − 2K²_α > 0 "
                "(printed 'K¹ = 2K²' in the paper, errata 11); the run goes ahead without the "
                "theorem's guarantee",
                TheoremConditionWarning,
                stacklevel=3,
            )


def _check_hover(scn: Scenario, spec: Any) -> None:
    weight = spec.total_mass * spec.gravity
    hover = weight / 4.0
    lo, hi = spec.quadrotor.thrust_min, spec.quadrotor.thrust_max
    if hi is not None and 4.0 * hi < weight:
        raise ScenarioError(
            "robot.thrust_max",
            f"four rotors of at most {hi:g} N give {4.0 * hi:g} N, less than the robot's "
            f"weight {spec.total_mass:g} kg × {spec.gravity:g} m/s² = {weight:.4g} N, so it "
            f"cannot hover; give thrust_max > {hover:.4g} N",
        )
    if lo is not None and lo > hover:
        raise ScenarioError(
            "robot.thrust_min",
            f"every rotor pushes at least {lo:g} N, more than the hover thrust {hover:.4g} N "
            f"per rotor ({spec.total_mass:g} kg), so the robot cannot hold still; give "
            f"thrust_min < {hover:.4g} N",
        )


def _check_avoidance(scn: Scenario) -> None:
    big_r, r = scn.avoidance.detection_radius, scn.avoidance.safe_distance
    if r >= big_r:
        raise ScenarioError(
            "avoidance.safe_distance",
            f"r = {r:g} m is not smaller than detection_radius R = {big_r:g} m, so the "
            "potential (42) has no room to act; give 0 < safe_distance < detection_radius",
        )


def _check_agents(scn: Scenario, n_joints: int, robot_name: str) -> None:
    for i, agent in enumerate(scn.agents):
        for field in ("joints", "joint_target"):
            values = getattr(agent, field)
            if values is not None and len(values) != n_joints:
                raise ScenarioError(
                    f"agents.{i}.{field}",
                    f"has {len(values)} angles but the '{robot_name}' arm has {n_joints} "
                    f"joints; give {n_joints} angles in rad (or leave {field} out for zeros)",
                )
    if not scn.avoidance.enabled or scn.n_agents < 2:
        return
    r = scn.avoidance.safe_distance
    pos = np.array([a.position for a in scn.agents], dtype=float)
    if scn.n_agents > _SPARSE_CHECK_MIN:
        # Large teams: only pairs within r matter; a k-d tree finds them in O(n log n).
        from scipy.spatial import cKDTree

        close = cKDTree(pos).query_pairs(r, output_type="ndarray")
        if close.size:
            close = np.sort(close, axis=1)
            i, j = (int(v) for v in close[np.lexsort((close[:, 1], close[:, 0]))[0]])
            d = float(np.linalg.norm(pos[i] - pos[j]))
            raise ScenarioError(
                f"agents.{j}.position",
                f"agents {i} and {j} start {d:.4g} m apart, within the safe "
                f"distance r = {r:g} m (avoidance.safe_distance); place every pair of "
                "agents more than r apart",
            )
        return
    with np.errstate(over="ignore", invalid="ignore"):
        dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    for i in range(scn.n_agents):
        for j in range(i + 1, scn.n_agents):
            if not dist[i, j] > r:
                raise ScenarioError(
                    f"agents.{j}.position",
                    f"agents {i} and {j} start {dist[i, j]:.4g} m apart, within the safe "
                    f"distance r = {r:g} m (avoidance.safe_distance); place every pair of "
                    "agents more than r apart",
                )


def _check_graph(scn: Scenario, field: str, cfg: GraphConfig) -> None:
    n = scn.n_agents
    if cfg.topology == "custom":
        adj = cfg.adjacency
        if adj is None:
            raise ScenarioError(
                f"{field}.adjacency",
                f"is required when topology = 'custom'; give an {n} x {n} matrix of weights, "
                "one row per agent",
            )
        rows = len(adj)
        widths = sorted({len(row) for row in adj})
        if rows != n or widths != [n]:
            size = (
                f"{rows} x {widths[0]}" if len(widths) == 1 else f"{rows} rows of lengths {widths}"
            )
            extra = max([rows, *widths])
            ghost = (
                f": indices {n}..{extra - 1} name agents that don't exist" if extra > n else ""
            )
            raise ScenarioError(
                f"{field}.adjacency",
                f"is {size} but the scenario has {n} agents (0..{n - 1}){ghost}; give an "
                f"{n} x {n} matrix, one row and column per agent",
            )
    elif cfg.adjacency is not None:
        raise ScenarioError(
            f"{field}.adjacency",
            f"is given but topology = '{cfg.topology}' does not use it; set topology = "
            "'custom' to use it, or remove adjacency",
        )
    if cfg.topology == "k_nearest":
        if cfg.k is None:
            raise ScenarioError(
                f"{field}.k",
                f"is required when topology = 'k_nearest'; give an integer in 1..{max(1, n - 1)}",
            )
    elif cfg.k is not None:
        raise ScenarioError(
            f"{field}.k",
            f"is given but topology = '{cfg.topology}' does not use it; set topology = "
            "'k_nearest' to use it, or remove k",
        )
    if cfg.topology != "custom" and cfg.weight <= 0.0 and n > 1:
        raise ScenarioError(
            f"{field}.weight",
            "is 0, so no agent hears any other (the graph has no edges); give a weight > 0, "
            "e.g. 0.5 (errata 12)",
        )

    from quadmanip.control.graph import make_graph

    positions = [a.position for a in scn.agents]
    if n > _SPARSE_CHECK_MIN and cfg.topology in ("ring", "path", "star", "k_nearest") and (
        cfg.topology != "k_nearest" or (cfg.k is not None and 1 <= cfg.k <= n - 1)
    ):
        # Large teams: the same graph, sparse (a dense n x n adjacency is 800 MB at 10^4).
        from scipy.sparse.csgraph import connected_components

        from quadmanip.sim.fast.graphs import sparse_adjacency

        adjacency = sparse_adjacency(cfg, np.asarray(positions, dtype=float))
        count, labels = connected_components(adjacency, directed=False)
        connected = count == 1
    else:
        try:
            graph = make_graph(
                cfg.topology, n, cfg.weight if cfg.weight > 0 else 1.0, adjacency=cfg.adjacency,
                positions=positions, k=cfg.k,
            )
        except QuadmanipInputError as exc:
            head, sep, detail = str(exc).partition(": ")
            sub = head.split("/")[-1].partition(".")[2] if sep else ""
            path = f"{field}.{sub}" if sub else field
            raise ScenarioError(path, detail if sep else str(exc)) from None
        connected = graph.is_connected()
        labels = None
    if not connected:
        from scipy.sparse.csgraph import connected_components

        if labels is None:
            _, labels = connected_components(graph.adjacency > 0.0, directed=False)
        groups = [sorted(np.flatnonzero(labels == c).tolist()) for c in np.unique(labels)]
        shown = " | ".join("{" + ", ".join(map(str, g)) + "}" for g in groups)
        where = {"custom": "adjacency", "k_nearest": "k"}.get(cfg.topology, "topology")
        raise ScenarioError(
            f"{field}.{where}",
            f"the graph is not connected: agents {shown} never exchange information, so "
            "the formation cannot reach consensus (Sec. 2.1); add edges joining the groups",
        )


def _check_timing(scn: Scenario) -> None:
    dt = scn.output.sample_dt
    if scn.duration < dt:
        raise ScenarioError(
            "duration",
            f"{scn.duration:g} s is shorter than output.sample_dt = {dt:g} s, so nothing "
            "would be logged; make duration >= sample_dt",
        )
