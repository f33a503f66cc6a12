"""A scenario's ``plugins``: the Python files that register its parts, loaded first.

``plugins = ["my_topology.py"]`` at the top of a scenario file names files relative to
that file's folder; ``load_scenario(…, plugins=[…])`` and ``quadmanip run … --plugin FILE``
add files relative to the working directory. Each is imported once
(:func:`quadmanip.registry.load_plugin`) before the scenario is validated, so the names
it registers are valid choices, and the scenario keeps them as absolute paths: whoever
runs it elsewhere (a sweep's Dask worker) loads the same files.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from quadmanip.errors import QuadmanipInputError, one_line
from quadmanip.registry import PluginError, load_plugin
from quadmanip.scenario.messages import ScenarioError, show_value

__all__ = ["load_plugins"]


def _absolute(path: str | Path, folder: Path) -> Path:
    file = Path(path).expanduser()
    return (file if file.is_absolute() else folder / file).resolve()


def load_plugins(
    raw: dict[str, Any],
    folder: Path | None,
    extra: Iterable[str | Path] = (),
    extra_field: str = "plugins",
) -> None:
    """Load ``raw["plugins"]`` (relative to ``folder``) and ``extra``; store absolute paths.

    ``folder`` is None for a built-in scenario, which may not list plugins of its own.
    A missing or failing file is a :class:`ScenarioError` on ``plugins.<i>``.
    """
    listed = raw.get("plugins", [])
    if not isinstance(listed, list) or not all(isinstance(p, str) for p in listed):
        raise ScenarioError(
            "plugins",
            f"expected a list of file paths, got {show_value(listed)}; write "
            'plugins = ["my_topology.py"] (relative to the scenario file)',
        )
    if listed and folder is None:
        raise ScenarioError(
            "plugins",
            "a built-in scenario loads no plugin files of its own; give them with "
            "--plugin FILE (plugins=[...] in Python), or save the scenario as a file of yours",
        )
    loaded: list[str] = []
    for i, entry in enumerate(listed):
        assert folder is not None
        if not entry.strip():
            raise ScenarioError(f"plugins.{i}", "is empty; give the path of a .py file")
        loaded.append(_load(_absolute(entry, folder), f"plugins.{i}"))
    for entry in extra:
        try:
            file = _absolute(entry, Path.cwd())
        except (OSError, RuntimeError, TypeError):
            raise QuadmanipInputError(
                f"{extra_field}: {one_line(str(entry))} is not a file path"
            ) from None
        load_plugin(file, field=extra_field)
        if str(file) not in loaded:
            loaded.append(str(file))
    if loaded or "plugins" in raw:
        raw["plugins"] = loaded


def _load(file: Path, field: str) -> str:
    try:
        load_plugin(file, field=field)
    except PluginError as exc:
        head, _, detail = str(exc).partition(": ")
        raise ScenarioError(head if head == field else field, detail or str(exc)) from None
    return str(file)


def check_listed(scn: Any) -> None:
    """Each part the scenario names from a plugin file comes from one it lists.

    A plugin stays registered for the life of the process, so without this a scenario
    that forgot its ``plugins`` would pass here and fail in a fresh process (a sweep's
    worker, the next ``quadmanip run``).
    """
    from quadmanip.registry import plugin_file

    listed = set(scn.plugins)
    named = [
        ("graph.topology", "topology", scn.graph.topology),
        ("control.law", "law", scn.control.law),
        ("avoidance.kind", "safety", scn.avoidance.kind),
        ("faults.disturbance.kind", "disturbance", scn.faults.disturbance.kind),
    ]
    if scn.velocity_graph is not None:
        named.append(("velocity_graph.topology", "topology", scn.velocity_graph.topology))
    for field, kind, name in named:
        file = plugin_file(kind, name)
        if file is not None and str(file) not in listed:
            shown = one_line(str(file))
            raise ScenarioError(
                field,
                f"'{name}' is registered by the plugin {shown}, which this scenario "
                f"does not load; add it to plugins (relative to the scenario file) or pass "
                f"--plugin {shown}, so that every process running the scenario loads it",
            )
