"""Where a dotted field sits in a TOML text: its line, best effort (for messages only)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from quadmanip.scenario.messages import Loc, parse_loc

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


def line_index(text: str) -> dict[tuple, int]:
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
            rest = line[key.end() :]
            for quote in ('"""', "'''"):
                if rest.count(quote) % 2 == 1:
                    in_string = quote
                    break
            if in_string is None:
                depth = max(0, _depth_change(rest))
    return lines


def locate_line(text: str | None, loc: Loc) -> int | None:
    """The line of the longest prefix of ``loc`` found in the TOML text."""
    if not text:
        return None
    try:
        index = line_index(text)
    except Exception:  # the locator is a nicety; never let it hide the real error
        return None
    for cut in range(len(loc), 0, -1):
        line = index.get(tuple(loc[:cut]))
        if line is not None:
            return line
    return None


def is_overridden(loc: Loc, overrides: Mapping[str, Any] | None) -> bool:
    for key in overrides or {}:
        if not isinstance(key, str):
            continue
        oloc = parse_loc(key.strip())
        n = min(len(oloc), len(loc))
        if n and tuple(oloc[:n]) == tuple(loc[:n]):
            return True
    return False
