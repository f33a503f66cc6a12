"""Bad input at the command line (issue 6): one line naming the field, exit 2, no traceback.

The loader's own tests (tests/unit/test_scenario_loader.py) cover each case's message;
these check that ``run`` and ``check`` turn every one of them into the same clean exit.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from quadmanip.cli import main

GOOD = """\
name = "two"
duration = 1.0
[[agents]]
position = [0.0, 0.0, 5.0]
[[agents]]
position = [5.0, 0.0, 5.0]
[avoidance]
detection_radius = 3.0
safe_distance = 1.0
"""

CASES = {
    "missing file": (None, "no such"),
    "not TOML": ("name = \n", "line 1"),
    "empty": ("", "empty"),
    "unknown key": (GOOD.replace("duration", "duraton"), "duration"),
    "wrong type": (GOOD.replace("duration = 1.0", 'duration = "long"'), "duration"),
    "NaN": (GOOD.replace("duration = 1.0", "duration = nan"), "duration"),
    "zero duration": (GOOD.replace("duration = 1.0", "duration = 0.0"), "duration"),
    "r >= R": (GOOD.replace("safe_distance = 1.0", "safe_distance = 3.0"), "safe_distance"),
    "start within r": (GOOD.replace("[5.0, 0.0, 5.0]", "[0.5, 0.0, 5.0]"), "agents"),
    "control rate": (GOOD + "[control]\nrate = -5.0\n", "control.rate"),
    "fault on a ghost agent": (
        GOOD + "[faults]\nagent_failure = [{agent = 7, time = 1.0}]\n", "faults.agent_failure"
    ),
    "fault on a missing edge": (
        GOOD.replace("[avoidance]", '[graph]\ntopology = "path"\n[avoidance]')
        + "[faults]\nedge_loss = [{edge = [0, 0]}]\n", "faults.edge_loss",
    ),
}


@pytest.mark.parametrize("command", ["run", "check"])
@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, command, case) -> None:
    text, needle = CASES[case]
    path = tmp_path / "scenario.toml"
    if text is not None:
        path.write_text(text)
    argv = [command, str(path)]
    if command == "run":
        argv += ["--out", str(tmp_path / "out"), "--quiet", "--no-figures"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith("quadmanip: error:")]
    assert len(errors) == 1, err
    assert needle.lower() in errors[0].lower(), errors[0]
    assert not (tmp_path / "out").exists()  # nothing written, nothing lost


def _cli(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadmanip.cli", *argv],
                          capture_output=True, text=True, timeout=120, cwd=cwd)


def test_paper_inertia_warns_and_strict_refuses(tmp_path) -> None:
    ok = _cli("check", "example1", cwd=tmp_path)
    assert ok.returncode == 0 and "warning" in ok.stderr and "triangle inequality" in ok.stderr
    strict = _cli("check", "example1", "--strict", cwd=tmp_path)
    assert strict.returncode == 2 and "triangle inequality" in strict.stderr
    assert "Traceback" not in strict.stderr


def test_no_traceback_from_a_real_process(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(GOOD.replace("safe_distance = 1.0", "safe_distance = -1.0"))
    for command in (["check", str(bad)], ["run", str(bad), "--out", str(tmp_path / "o")]):
        proc = _cli(*command, cwd=tmp_path)
        assert proc.returncode == 2
        assert "Traceback" not in proc.stderr
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and "safe_distance" in lines[0], proc.stderr
