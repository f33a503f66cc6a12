"""Names for the parts of a closed loop, and loading a user's file that adds one.

Every replaceable part of a run — a per-agent law, a coupling between agents, a safety
filter, a topology, a disturbance, a message exchange, a sensing model — is registered
under a *kind* and a *name*; a scenario picks one by name (``control.law = "simplified"``,
``avoidance.kind = "apf"``, …) and the schema takes its choices from here, so a part
added in one file is a valid choice everywhere without touching the schema::

    from quadmanip.registry import register

    @register("law", "pd-gravity")
    class PDGravity: ...

A user's Python file is loaded by path (``plugins = ["my_law.py"]`` in a scenario,
relative to the TOML, or ``quadmanip run … --plugin FILE``); importing it runs its
``@register`` lines. docs/extending.md walks through writing one of each kind.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from quadmanip.errors import QuadmanipInputError, one_line

#: The kinds of part, each with what it is (for messages and docs).
KINDS: dict[str, str] = {
    "law": "a per-agent control law (CasADi, compiled into the closed-loop kernel)",
    "coupling": "a term between agents (consensus, avoidance potential)",
    "safety": "a safety filter on the commanded force",
    "topology": "a communication graph",
    "disturbance": "an external force on the robots' bodies",
    "exchange": "a message-exchange model (delay, loss)",
    "sensing": "a sensing model (noise, range)",
}

T = TypeVar("T")

_PARTS: dict[str, dict[str, Any]] = {kind: {} for kind in KINDS}
_ORIGIN: dict[tuple[str, str], str] = {}
_PLUGIN_PREFIX = "quadmanip_plugin_"


class PluginError(QuadmanipInputError):
    """A plugin file that cannot be loaded, or a name registered twice."""


def _check_kind(kind: str) -> dict[str, Any]:
    try:
        return _PARTS[kind]
    except KeyError:
        raise PluginError(
            f"registry: unknown kind {one_line(repr(kind))}; the kinds are {', '.join(KINDS)}"
        ) from None


def register(kind: str, name: str) -> Callable[[T], T]:
    """Decorator: make ``obj`` the part called ``name`` of ``kind``.

    Registering a name twice from two different places is an error (a plugin must not
    silently replace a built-in); re-running the same module (a reload) is allowed.
    """
    parts = _check_kind(kind)
    if not name or not name.replace("-", "_").replace(".", "_").isidentifier():
        raise PluginError(
            f"registry: {kind} name {one_line(repr(name))} must be a word "
            "(letters, digits, '-', '_' or '.')"
        )

    def add(obj: T) -> T:
        origin = getattr(obj, "__module__", "?")
        previous = _ORIGIN.get((kind, name))
        if previous is not None and previous != origin:
            raise PluginError(
                f"registry: {kind} {name!r} is already registered by {_shown(previous)}; "
                f"{_shown(origin)} must choose another name"
            )
        parts[name] = obj
        _ORIGIN[(kind, name)] = origin
        return obj

    return add


def _shown(module: str) -> str:
    """A registering module as a user knows it: a plugin's file, else the module's name."""
    file = getattr(sys.modules.get(module), "__file__", None)
    return one_line(str(file)) if module.startswith(_PLUGIN_PREFIX) and file else module


def plugin_file(kind: str, name: str) -> Path | None:
    """The file of the plugin that registered ``name`` of ``kind`` (None: a built-in)."""
    _check_kind(kind)
    origin = _ORIGIN.get((kind, name), "")
    file = getattr(sys.modules.get(origin), "__file__", None)
    return Path(file) if origin.startswith(_PLUGIN_PREFIX) and file else None


def describe_failure(exc: BaseException, file: Path | None) -> str:
    """``exc`` in one line, with the line of ``file`` (a plugin) where it was raised."""
    line = _line_in(exc, file) if file is not None else None
    where = f" (at {one_line(str(file))}:{line})" if line else ""
    return f"{type(exc).__name__}: {one_line(str(exc))}{where}"


def names(kind: str) -> list[str]:
    """The registered names of ``kind``, sorted."""
    return sorted(_check_kind(kind))


def lookup(kind: str, name: str, field: str | None = None) -> Any:
    """The part ``name`` of ``kind``; unknown names get one line listing the choices."""
    parts = _check_kind(kind)
    try:
        return parts[name]
    except KeyError:
        where = field or kind
        raise PluginError(
            f"{where}: unknown {kind} {one_line(repr(name))}; choose one of "
            f"{', '.join(sorted(parts)) or '(none registered)'}, or register your own "
            "in a plugin file (docs/extending.md)"
        ) from None


def parameters(kind: str, name: str, field: str | None = None) -> dict[str, bool]:
    """The options the part ``name`` of ``kind`` takes (its factory's keyword
    parameters), each with whether it is required."""
    factory = lookup(kind, name, field=field)
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # pragma: no cover - a builtin without a signature
        return {}
    return {
        p.name: p.default is inspect.Parameter.empty
        for p in signature.parameters.values()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    }


def construct(
    kind: str,
    name: str,
    kwargs: Mapping[str, Any],
    *,
    field: str,
    noun: str,
    protocol: type,
    members: Sequence[str],
    hint: str,
) -> Any:
    """``factory(**kwargs)`` for the part ``name`` of ``kind``, checked against ``protocol``.

    A plugin's factory that raises, or an answer that is not a ``protocol`` (it lacks one
    of ``members``), is one line naming ``field``; a built-in's own failure propagates.
    """
    factory = lookup(kind, name, field=field)
    file = plugin_file(kind, name)
    try:
        part = factory(**kwargs)
    except QuadmanipInputError:
        raise
    except Exception as exc:
        if file is None:
            raise
        raise QuadmanipInputError(
            f"{field}: the {name!r} {noun} refused its options: {describe_failure(exc, file)}"
        ) from None
    if not isinstance(part, protocol):
        missing = [m for m in members if not hasattr(part, m)] or list(members)
        raise QuadmanipInputError(
            f"{field}: the {name!r} {noun} is not a {protocol.__name__} (it has no "
            f"{', '.join(missing)}); {hint}"
        )
    return part


def items(kind: str) -> Iterator[tuple[str, Any]]:
    """(name, part) pairs of ``kind``, sorted by name."""
    parts = _check_kind(kind)
    for name in sorted(parts):
        yield name, parts[name]


def load_plugin(path: str | Path, field: str = "plugins") -> str:
    """Import the Python file at ``path`` (its ``@register`` lines run); return its module name.

    The module is named after a hash of its resolved path, so loading the same file twice
    reuses it and two files called ``my_law.py`` in different folders do not collide.
    """
    file = Path(path).expanduser()
    shown = one_line(str(path))
    if file.suffix != ".py":
        raise PluginError(f"{field}: {shown} is not a Python file (.py)")
    if not file.is_file():
        raise PluginError(f"{field}: no such plugin file {shown}")
    resolved = file.resolve()
    module_name = _PLUGIN_PREFIX + hashlib.sha256(str(resolved).encode()).hexdigest()[:12]
    if module_name in sys.modules:
        return module_name
    spec = importlib.util.spec_from_file_location(module_name, resolved)
    if spec is None or spec.loader is None:  # pragma: no cover - a .py file always has one
        raise PluginError(f"{field}: cannot import {shown}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except PluginError:
        del sys.modules[module_name]
        raise
    except Exception as exc:  # a user's file: its failure is input, reported in one line
        del sys.modules[module_name]
        line = _line_in(exc, resolved)
        where = f"{shown}:{line}" if line else shown
        raise PluginError(
            f"{field}: plugin {where} failed to load: {type(exc).__name__}: {one_line(str(exc))}"
        ) from None
    return module_name


def _line_in(exc: BaseException, file: Path) -> int | None:
    """The last line of ``file`` in the traceback of ``exc`` (where the plugin broke)."""
    tb, line = exc.__traceback__, None
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename) == file:
            line = tb.tb_lineno
        tb = tb.tb_next
    if line is None and isinstance(exc, SyntaxError) and exc.lineno:
        return exc.lineno
    return line
