"""Limits on the shape of scenario input: file size and nesting depth (issue 10).

A scenario is a few kilobytes and at most six levels deep (``faults.wind.gusts.N.velocity``).
Input far beyond that is refused with one line before anything recursive touches it:

* a file over :data:`MAX_FILE_BYTES` is refused before it is read;
* arrays and inline tables nested deeper than :data:`MAX_DEPTH` are found by a scan of
  the text (strings and comments skipped), before :mod:`tomllib`, which recurses once per
  level, can exhaust the stack; a ``RecursionError`` that gets past the scan is caught;
* tables nested deeper than that by dotted keys or headers (``[a.a.a…]``, which tomllib
  builds without recursing), and deep values handed to the Python API, are found by an
  iterative walk (:func:`check_depth`) before the overrides deep-copy them.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.scenario.messages import Loc, ScenarioError, dotted_path, type_at
from quadmanip.scenario.toml_lines import locate_line

MAX_FILE_BYTES = 10 * 2**20
#: Containers inside containers, the document's own table counted: a scenario needs 6.
MAX_DEPTH = 32

# Strings and comments, whose brackets do not nest anything (multi-line ones first).
_SKIP_RE = re.compile(
    r'"""(?:\\.|[^\\])*?"{3,5}|\'\'\'.*?\'{3,5}|"(?:\\.|[^"\\\n])*"|\'[^\'\n]*\'|#[^\n]*',
    re.S,
)


def _too_deep(what: str) -> str:
    return (
        f"{what} nested more than {MAX_DEPTH} levels deep, far beyond any scenario field "
        "(the deepest, faults.wind.gusts.N.velocity, is 6); remove the extra nesting"
    )


def check_file_size(label: str, path: Path, what: str = "scenario") -> None:
    """Refuse a ``what`` file (scenario, sweep) over :data:`MAX_FILE_BYTES` before reading it."""
    try:
        size = path.stat().st_size
    except OSError:
        return  # reading it will say what is wrong
    if size > MAX_FILE_BYTES:
        raise QuadmanipInputError(
            one_line(
                f"{label}: the file is {size / 2**20:.1f} MB, "
                f"over the {MAX_FILE_BYTES / 2**20:g} MB "
                f"a {what} file may have (one is a few kB); give the {what} file itself"
            )
        )


def deep_bracket(text: str) -> tuple[int, int] | None:
    """(offset where the outermost array/inline table opens, offset where it gets too deep).

    None when no array or inline table in ``text`` nests deeper than :data:`MAX_DEPTH`.
    Table headers (``[a]``, ``[[a]]``) open and close on their line and count as one or two.
    """
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return None
    if any(c in text for c in "\"'#"):
        text_code = _SKIP_RE.sub(lambda m: " " * len(m.group().encode("utf-8")), text)
    else:
        text_code = text
    b = np.frombuffer(text_code.encode("utf-8"), np.uint8)
    step = (b == ord("[")).astype(np.int32) + (b == ord("{"))
    step -= (b == ord("]")).astype(np.int32) + (b == ord("}"))
    depth = np.cumsum(step)
    over = np.flatnonzero(depth > MAX_DEPTH)
    if not over.size:
        return None
    end = int(over[0])
    level0 = np.flatnonzero(depth[:end] <= 0)
    start = int(level0[-1]) + 1 if level0.size else 0
    # byte offsets to character offsets (the text may hold non-ASCII characters)
    raw = text.encode("utf-8")
    return len(raw[:start].decode("utf-8", "ignore")), len(raw[:end].decode("utf-8", "ignore"))


def loads(text: str, label: str, *, lines: bool = True) -> dict[str, Any]:
    """:func:`tomllib.loads`, refusing nesting beyond :data:`MAX_DEPTH` with one line.

    Syntax errors still raise :class:`tomllib.TOMLDecodeError` for the caller to word.
    ``lines`` adds the line of the too-deep value (and its key) to the message.
    """
    found = deep_bracket(text)
    if found is not None:
        start, end = found
        where = ""
        if lines:
            line = text.count("\n", 0, start) + 1
            key = _key_on_line(text, line)
            where = f"{key} (line {line}): " if key else f"(line {line}): "
        raise QuadmanipInputError(one_line(f"{label}: {where}{_too_deep('arrays or tables')}"))
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise QuadmanipInputError(
            one_line(f"{label}: {_too_deep('arrays or tables')} (the TOML parser gave up)")
        ) from None


def _key_on_line(text: str, line: int) -> str:
    """The dotted key whose value starts on ``line`` (best effort, "" if unknown)."""
    from quadmanip.scenario.toml_lines import line_index

    head = "\n".join(text.splitlines()[:line])
    try:
        index = line_index(head)
    except Exception:  # the locator is a nicety
        return ""
    here: list[tuple[Any, ...]] = [k for k, v in index.items() if v == line]
    if not here:
        return ""
    longest: tuple[Any, ...] = max(here, key=len)
    return dotted_path(longest)


def deepest(value: Any, limit: int = MAX_DEPTH) -> Loc | None:
    """The path to the first container nested more than ``limit`` deep in ``value``, or None.

    Iterative (no recursion), and it stops at ``limit``: a value that contains itself
    comes back as too deep instead of looping.
    """
    containers = (Mapping, list, tuple)
    stack: list[tuple[Any, Loc]] = [(value, ())] if isinstance(value, containers) else []
    while stack:
        item, loc = stack.pop()
        if len(loc) >= limit:
            return loc
        children = item.items() if isinstance(item, Mapping) else enumerate(item)
        stack.extend((v, (*loc, k)) for k, v in children if isinstance(v, containers))
    return None


def _field_part(loc: Loc) -> Loc:
    """The part of ``loc`` the schema knows, and one more: the field the nesting hangs off."""
    for cut in range(1, len(loc) + 1):
        if type_at(loc[:cut]) is None:
            return loc[:cut]
    return loc


def check_depth(
    raw: Any,
    *,
    label: str | None = None,
    text: str | None = None,
    prefix: Loc = (),
    override: bool = False,
) -> None:
    """Refuse ``raw`` if it nests deeper than :data:`MAX_DEPTH` (a :class:`ScenarioError`).

    ``prefix`` is where ``raw`` sits in the scenario (an override's path); ``text`` is the
    TOML it came from, to name the line.
    """
    loc = deepest(raw, MAX_DEPTH - len(prefix))
    if loc is None:
        return
    field = prefix if override and prefix else _field_part((*prefix, *loc))
    line = None if override else locate_line(text, field)
    raise ScenarioError(
        dotted_path(field), _too_deep("tables or arrays"), file=label, line=line, override=override
    )
