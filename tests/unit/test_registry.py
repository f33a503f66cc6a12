"""quadmanip.registry: named parts, refused duplicates, and plugin files loaded by path."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from quadmanip import registry
from quadmanip.registry import PluginError

_KIND = "sensing"  # no built-ins registered under it today: the test's names are its own


@pytest.fixture(autouse=True)
def _clean_registry():
    """Forget whatever a test registers or loads (the registry is process-wide)."""
    parts = {kind: dict(table) for kind, table in registry._PARTS.items()}
    origins = dict(registry._ORIGIN)
    modules = set(sys.modules)
    yield
    for kind, table in registry._PARTS.items():
        table.clear()
        table.update(parts[kind])
    registry._ORIGIN.clear()
    registry._ORIGIN.update(origins)
    for name in set(sys.modules) - modules:
        if name.startswith("quadmanip_plugin_"):
            del sys.modules[name]


def _plugin(folder: Path, name: str, body: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(body), encoding="utf-8")
    return path


_GOOD = """
    from quadmanip.registry import register

    LOADS = []
    LOADS.append(1)

    @register("sensing", "test-ideal")
    class Ideal:
        pass
"""


def test_register_lookup_and_names() -> None:
    @registry.register(_KIND, "test-one")
    class One:
        pass

    assert registry.lookup(_KIND, "test-one") is One
    assert "test-one" in registry.names(_KIND)
    assert ("test-one", One) in list(registry.items(_KIND))
    assert registry.names(_KIND) == sorted(registry.names(_KIND))
    assert registry.plugin_file(_KIND, "test-one") is None  # not from a plugin file
    # the same module registering the name again (a reload) is allowed
    registry.register(_KIND, "test-one")(One)
    assert set(registry.KINDS) >= {"law", "safety", "topology", "disturbance"}


def test_unknown_names_and_kinds_are_one_line_listing_the_choices() -> None:
    registry.register(_KIND, "test-a")(type("A", (), {}))
    with pytest.raises(
        PluginError,
        match=r"^scn\.field: unknown sensing 'nope'; choose one "
        r"of .*test-a.*register your own in a plugin file",
    ) as info:
        registry.lookup(_KIND, "nope", field="scn.field")
    assert "\n" not in str(info.value)
    with pytest.raises(PluginError, match=r"unknown kind 'gadget'; the kinds are law, "):
        registry.names("gadget")
    with pytest.raises(PluginError, match="must be a word"):
        registry.register(_KIND, "two words")


def test_duplicate_names_from_two_modules_are_refused(tmp_path: Path) -> None:
    registry.register(_KIND, "test-dup")(type("Here", (), {}))
    other = _plugin(
        tmp_path,
        "other.py",
        """
        from quadmanip.registry import register

        @register("sensing", "test-dup")
        class There:
            pass
    """,
    )
    with pytest.raises(
        PluginError,
        match=r"sensing 'test-dup' is already registered by "
        rf"{__name__}; {tmp_path}.*other\.py must choose another name",
    ):
        registry.load_plugin(other)
    assert registry.lookup(_KIND, "test-dup").__name__ == "Here"  # the first one stays


def test_two_files_registering_one_name_name_both_files(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = _plugin(tmp_path / "a", "same.py", _GOOD)
    second = _plugin(tmp_path / "b", "same.py", _GOOD)
    registry.load_plugin(first)
    with pytest.raises(PluginError, match=r"already registered by .*a/same\.py; .*b/same\.py"):
        registry.load_plugin(second)


def test_plugin_loaded_by_path_and_reused_when_loaded_twice(tmp_path: Path) -> None:
    path = _plugin(tmp_path, "ideal.py", _GOOD)
    module = registry.load_plugin(path)
    assert registry.lookup(_KIND, "test-ideal").__name__ == "Ideal"
    assert registry.plugin_file(_KIND, "test-ideal") == path.resolve()
    again = registry.load_plugin(str(tmp_path / "." / "ideal.py"))  # the same file
    assert again == module
    assert sys.modules[module].LOADS == [1]  # executed once


@pytest.mark.parametrize(
    ("body", "line", "error"),
    [
        ("x = 1\ndef broken(:\n    pass\n", 2, "SyntaxError"),
        (
            "import math\n\nraise RuntimeError('no sensor here')\n",
            3,
            "RuntimeError: no sensor here",
        ),
        ("def f():\n    return 1 / 0\n\nf()\n", 2, "ZeroDivisionError"),
    ],
)
def test_a_failing_plugin_is_one_line_naming_file_and_line(
    tmp_path: Path, body: str, line: int, error: str
) -> None:
    path = _plugin(tmp_path, "bad.py", body)
    with pytest.raises(PluginError) as info:
        registry.load_plugin(path, field="--plugin")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"--plugin: plugin {path.resolve()}:{line} failed to load: ")
    assert error in message
    assert not any(
        m.startswith("quadmanip_plugin_")
        and getattr(sys.modules[m], "__file__", None) == str(path.resolve())
        for m in sys.modules
    )  # not half-loaded
    path.write_text(textwrap.dedent(_GOOD), encoding="utf-8")  # fixed: it loads now
    registry.load_plugin(path)
    assert "test-ideal" in registry.names(_KIND)


def test_missing_and_non_python_files(tmp_path: Path) -> None:
    with pytest.raises(PluginError, match=r"^plugins: no such plugin file .*missing\.py$"):
        registry.load_plugin(tmp_path / "missing.py")
    text = tmp_path / "notes.txt"
    text.write_text("hi")
    with pytest.raises(PluginError, match=r"notes\.txt is not a Python file \(\.py\)"):
        registry.load_plugin(text)


def test_describe_failure_points_at_the_plugin_line(tmp_path: Path) -> None:
    path = _plugin(
        tmp_path,
        "raises.py",
        """
        def go():
            raise ValueError("bad\\nvalue")
    """,
    )
    module = sys.modules[registry.load_plugin(path)]
    try:
        module.go()
    except ValueError as exc:
        text = registry.describe_failure(exc, path.resolve())
    assert text == f"ValueError: bad\\nvalue (at {path.resolve()}:3)"
