"""The base scenario of a sweep file: which one it names, its text, its plugins, its paths.

A sweep's ``base`` is a built-in scenario name or a scenario file relative to the sweep
file (:func:`resolve_base` gives its kind, reference and TOML text, with a did-you-mean
hint when it is neither); a file's ``plugins`` are read now (:func:`base_plugins`), since
their text is shipped to the workers and decides the run ids as the scenario's does; and
every dotted path of ``[overrides]`` and ``[axes]`` is tried on it once
(:func:`check_paths`), so an unknown path fails at parse time rather than in every run.
Each failure is one line naming the sweep file and the ``base`` key
(:func:`~quadmanip.sweep.values.spec_error`); :mod:`quadmanip.sweep.spec` uses these.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.scenario.limits import check_file_size
from quadmanip.sweep.values import show_value, spec_error

__all__ = ["base_plugins", "builtin_names", "check_paths", "resolve_base"]


def builtin_names() -> list[str]:
    """The names of the built-in scenarios."""
    from quadmanip.scenario import list_builtin

    return [name for name, _ in list_builtin()]


def resolve_base(label: str, base: Any, where_dir: Path | None) -> tuple[str, str, str]:
    """(kind, ref, text) of the base scenario."""
    if not isinstance(base, str) or not base.strip():
        raise spec_error(
            label, "base", f"must be a built-in scenario name or a path, got {show_value(base)}"
        )
    names = builtin_names()
    candidate = Path(base)
    if where_dir is not None and not candidate.is_absolute():
        candidate = where_dir / candidate
    try:
        is_file = candidate.is_file()
    except (OSError, ValueError):  # a name too long for a path, a NUL in it
        is_file = False
    if is_file:
        check_file_size(f"{label}: base", candidate)
        try:
            return "file", str(candidate.resolve()), candidate.read_text("utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise spec_error(label, "base", f"{candidate}: cannot be read ({exc})") from None
    if base in names:
        text = resources.files("quadmanip.scenario").joinpath("builtin", f"{base}.toml")
        return "builtin", base, text.read_text("utf-8")
    close = difflib.get_close_matches(base, names, n=1)
    hint = (
        f"did you mean '{close[0]}'?"
        if close
        else (f"use one of {', '.join(names)} or a .toml path relative to the sweep file")
    )
    raise spec_error(
        label, "base", f"{show_value(base)} is neither a built-in scenario nor a file; {hint}"
    )


def base_plugins(
    label: str, base_kind: str, base_ref: str, raw_base: Mapping[str, Any]
) -> tuple[tuple[str, str], ...]:
    """(absolute path, text) of each file in the base scenario's ``plugins``."""
    listed = raw_base.get("plugins", [])
    if base_kind != "file" or not isinstance(listed, list):
        return ()  # the loader refuses these in every run, with its own message
    out = []
    for i, entry in enumerate(listed):
        if not isinstance(entry, str):
            continue
        path = (Path(base_ref).parent / Path(entry).expanduser()).resolve()
        try:
            out.append((str(path), path.read_text("utf-8")))
        except (OSError, UnicodeDecodeError) as exc:
            raise spec_error(
                label,
                "base",
                f"plugins.{i}: {one_line(str(path))} cannot be "
                f"read ({getattr(exc, 'strerror', None) or exc}); give the path "
                "of a .py file relative to the scenario file",
            ) from None
    return tuple(out)


def check_paths(label: str, where: str, raw_base: dict, values: Mapping[str, Any]) -> None:
    """Unknown dotted paths fail now, not in every run (values are checked per run)."""
    from quadmanip.scenario import apply_overrides

    try:
        apply_overrides(raw_base, values)
    except QuadmanipInputError as exc:
        raise spec_error(label, where, str(exc)) from None
