"""A scenario's warnings name its file and line, and come only once it has passed (issue 10).

Also the wording of what the caller can do: ``--strict`` / ``strict=True`` (not "drop
strict"), and every built-in name, ``swarm`` included, where a scenario is not found.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from quadmanip import AerialManipulator
from quadmanip.cli import main
from quadmanip.errors import (
    ModelError,
    PhysicalConsistencyWarning,
    QuadmanipInputError,
    TheoremConditionWarning,
)
from quadmanip.scenario import list_builtin, load_scenario

PAPER = """\
name = "paper-pair"
duration = 1.0

[robot]
preset = "paper"

[[agents]]
position = [0.0, 0.0, 5.0]

[[agents]]
position = [5.0, 0.0, 5.0]

[avoidance]
detection_radius = 3.0
safe_distance = 1.0
"""
PRESET_LINE = 5  # preset = "paper"


def _write(tmp_path: Path, text: str, name: str = "my.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _load(*args, **kwargs) -> list[warnings.WarningMessage]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_scenario(*args, **kwargs)
    return list(caught)


def _only(caught: list[warnings.WarningMessage], category: type[Warning]):
    found = [w for w in caught if issubclass(w.category, category)]
    assert len(found) == 1, [str(w.message) for w in caught]
    return found[0]


def test_inertia_warning_names_the_scenario_file_and_line(tmp_path) -> None:
    assert PAPER.splitlines()[PRESET_LINE - 1] == 'preset = "paper"'
    path = _write(tmp_path, PAPER)
    warning = _only(_load(path), PhysicalConsistencyWarning)
    assert (warning.filename, warning.lineno) == (str(path), PRESET_LINE)
    message = str(warning.message)
    assert message.startswith(f"{path}: robot.preset (line {PRESET_LINE}): the 'paper' preset's ")
    assert "quadrotor.inertia breaks the triangle inequality" in message
    assert "preset = 'physical'" in message and "--strict or strict=True" in message
    assert "<string>" not in warning.filename and "\n" not in message


def test_preset_set_by_an_override_says_so(tmp_path) -> None:
    path = _write(tmp_path, PAPER.replace('"paper"', '"physical"'))
    assert not [w for w in _load(path) if issubclass(w.category, PhysicalConsistencyWarning)]
    warning = _only(_load(path, {"robot.preset": "paper"}), PhysicalConsistencyWarning)
    assert str(warning.message).startswith(f"{path}: robot.preset (override): ")


def test_a_builtin_names_its_file(tmp_path) -> None:
    warning = _only(_load("example1"), PhysicalConsistencyWarning)
    assert str(warning.message).startswith("builtin/example1.toml: robot.preset (line ")
    assert warning.filename == "builtin/example1.toml" and warning.lineno > 1


def test_theorem_warning_names_the_gains_line(tmp_path) -> None:
    text = PAPER.replace('"paper"', '"physical"') + "\n[gains]\nk_alpha1 = [5.0, 1.0]\n"
    path = _write(tmp_path, text)
    line = text.splitlines().index("k_alpha1 = [5.0, 1.0]") + 1
    warning = _only(_load(path), TheoremConditionWarning)
    assert (warning.filename, warning.lineno) == (str(path), line)
    head = f"{path}: gains.k_alpha1/k_alpha2 (line {line}): joint 1"
    assert str(warning.message).startswith(head)


@pytest.mark.parametrize(
    "bad",
    [
        ("safe_distance = 1.0", "safe_distance = 4.0"),  # r >= R: a cross-field check
        ("duration = 1.0", "duration = -1.0"),  # the schema
    ],
)
def test_a_refused_scenario_warns_nothing(tmp_path, bad) -> None:
    text = PAPER.replace(*bad) + "\n[gains]\nk_alpha1 = [5.0, 1.0]\n"
    path = _write(tmp_path, text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(QuadmanipInputError):
            load_scenario(path)
    assert [str(w.message) for w in caught] == []


def test_the_callers_filters_apply_after_validation(tmp_path) -> None:
    """An "error" filter turns the warning into an exception only for a valid scenario."""
    text = PAPER.replace("safe_distance = 1.0", "safe_distance = 4.0")
    refused = _write(tmp_path, text, "r.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("error", PhysicalConsistencyWarning)
        with pytest.raises(QuadmanipInputError, match="safe_distance"):
            load_scenario(refused)
        with pytest.raises(PhysicalConsistencyWarning, match="robot.preset"):
            load_scenario(_write(tmp_path, PAPER))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        load_scenario(_write(tmp_path, PAPER))
    assert not [w for w in caught if issubclass(w.category, PhysicalConsistencyWarning)]


def test_the_python_api_warning_points_at_the_callers_line() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        line = sys._getframe().f_lineno + 1
        AerialManipulator.paper()
    warning = _only(caught, PhysicalConsistencyWarning)
    assert (warning.filename, warning.lineno) == (__file__, line)
    assert "strict=True makes this an error" in str(warning.message)


def test_cli_prints_the_error_alone_for_a_refused_paper_scenario(tmp_path) -> None:
    refused = _write(tmp_path, PAPER.replace("safe_distance = 1.0", "safe_distance = 4.0"))
    ok = _write(tmp_path, PAPER, "ok.toml")
    run = [sys.executable, "-m", "quadmanip.cli", "check"]
    bad = subprocess.run([*run, str(refused)], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.splitlines() == [bad.stderr.strip()]  # one line: the error
    assert bad.stderr.startswith(f"quadmanip: error: {refused}: avoidance.safe_distance")
    good = subprocess.run([*run, str(ok)], capture_output=True, text=True, timeout=120)
    assert good.returncode == 0
    assert good.stderr.strip() == good.stderr.strip().splitlines()[0]
    assert good.stderr.startswith(
        f"quadmanip: warning: {ok}: robot.preset (line {PRESET_LINE}): the 'paper' preset's"
    )


# ----------------------------------------------------------------- strict wording
def _error(*args, **kwargs) -> str:
    with pytest.raises(QuadmanipInputError) as info:
        load_scenario(*args, **kwargs)
    return str(info.value)


def test_strict_from_the_caller_says_leave_out_strict(tmp_path) -> None:
    msg = _error(_write(tmp_path, PAPER), strict=True)
    assert "drop strict" not in msg
    assert msg.endswith(
        "use preset = 'physical' for a real airframe, or leave out --strict "
        "(strict=False in Python) to reproduce the paper"
    )
    assert msg.count("; ") == 1  # the Python fix of paper_spec is not repeated here


def test_strict_from_the_file_says_set_robot_strict_false(tmp_path) -> None:
    path = _write(tmp_path, PAPER.replace('preset = "paper"', 'preset = "paper"\nstrict = true'))
    msg = _error(path)
    assert msg.endswith("or set robot.strict = false to reproduce the paper")
    both = _error(path, strict=True)
    assert both.endswith(
        "or set robot.strict = false and leave out --strict (strict=False in Python) to "
        "reproduce the paper"
    )


def test_strict_in_python_says_strict_false() -> None:
    with pytest.raises(ModelError) as info:
        AerialManipulator.paper(strict=True)
    assert str(info.value).endswith(
        "use AerialManipulator.physical() for a real airframe, or strict=False to reproduce "
        "the paper"
    )


# ----------------------------------------------------------------- names where none is found
NAMES = [name for name, _ in list_builtin()]


def test_every_builtin_is_listed_for_a_missing_file(tmp_path, monkeypatch, capsys) -> None:
    assert "swarm" in NAMES
    monkeypatch.chdir(tmp_path)
    assert main(["run", "my.toml", "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadmanip: error: my.toml: no such file;") and "\n" not in err
    assert err.endswith(f"the built-in names ({', '.join(NAMES)})")


def test_every_builtin_is_offered_for_an_unknown_name(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert _error("nothing-like-it").endswith(
        f"use one of {', '.join(NAMES)} or a path to a .toml file"
    )
    assert _error("swarn").endswith("did you mean 'swarm'?")
