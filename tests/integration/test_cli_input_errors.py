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
        GOOD + "[faults]\nagent_failure = [{agent = 7, time = 1.0}]\n",
        "faults.agent_failure",
    ),
    "fault on a missing edge": (
        GOOD.replace("[avoidance]", '[graph]\ntopology = "path"\n[avoidance]')
        + "[faults]\nedge_loss = [{edge = [0, 0]}]\n",
        "faults.edge_loss",
    ),
    # issue 10: what run used to refuse only after check had passed it, and worse
    "deep nesting": (GOOD + "x = " + "[" * 400 + "]" * 400 + "\n", "nested more than"),
    "deep tables": (GOOD + "[" + ".".join(["t"] * 400) + "]\n", "nested more than"),
    "absurd weight": (GOOD + "[graph]\nweight = 1e308\n", "graph.weight"),
    "absurd radius": (
        GOOD.replace("detection_radius = 3.0", "detection_radius = 1e308"),
        "avoidance.detection_radius",
    ),
    "absurd duration": (GOOD.replace("duration = 1.0", "duration = 1e308"), "duration"),
    "absurd tolerance": (GOOD + "[solver]\nrtol = 1e308\n", "solver.rtol"),
    "tiny sample_dt": (GOOD + "[output]\nsample_dt = 1e-300\n", "output.sample_dt"),
    "log beyond memory": (
        GOOD.replace("duration = 1.0", "duration = 1e6") + "[output]\nsample_dt = 1e-6\n",
        "available",
    ),
    "inverted fault limits": (
        GOOD + "[faults.actuators]\nthrust_min = 5.0\nthrust_max = 1.0\n",
        "faults.actuators.thrust_min",
    ),
    "unknown law": (GOOD + '[control]\nlaw = "pd"\n', "control.law"),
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


@pytest.mark.parametrize("command", ["run", "check"])
def test_a_team_too_large_for_memory_is_refused_up_front(tmp_path, capsys, command) -> None:
    argv = [command, "swarm", "--agents", "100000000"]
    if command == "run":
        argv += ["--out", str(tmp_path / "out"), "--quiet", "--no-figures"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("quadmanip: error: --agents: 100000000"), err
    assert "available" in err[0] and not (tmp_path / "out").exists()


def _cli(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "quadmanip.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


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


# ----------------------------------------------------------------- issue 10: --out
@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if `run` starts simulating: its --out must be refused before."""
    import quadmanip.scenario.build

    def refuse(*args, **kwargs):
        raise AssertionError("simulated although --out was bad")

    monkeypatch.setattr(quadmanip.scenario.build, "simulate", refuse)


def _error_lines(capsys) -> list[str]:
    err = capsys.readouterr().err.strip().splitlines()
    return [line for line in err if line.startswith("quadmanip: error:")]


def test_run_out_under_a_file_is_refused_before_simulating(tmp_path, capsys, no_simulation) -> None:
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(GOOD)
    blocker = tmp_path / "results"
    blocker.write_text("not a folder")
    for out in (blocker / "sub", blocker / "a" / "b", blocker):
        assert main(["run", str(scenario), "--out", str(out), "--quiet"]) == 2
        errors = _error_lines(capsys)
        assert len(errors) == 1 and "results" in errors[0] and "--out" in errors[0], errors
    assert blocker.read_text() == "not a folder"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results", "scenario.toml"]


@pytest.mark.parametrize(
    "earlier", ["figures/fig04_trajectory.png", "trajectories.nc", "summary.json", "animation.gif"]
)
def test_run_refuses_a_folder_with_earlier_output(tmp_path, capsys, no_simulation, earlier) -> None:
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(GOOD)
    out = tmp_path / "out"
    (out / earlier).parent.mkdir(parents=True, exist_ok=True)
    (out / earlier).write_bytes(b"earlier result")
    assert main(["run", str(scenario), "--out", str(out), "--quiet"]) == 2
    errors = _error_lines(capsys)
    assert len(errors) == 1 and "--overwrite" in errors[0], errors
    assert (out / earlier).read_bytes() == b"earlier result"
    with pytest.raises(AssertionError, match="simulated"):  # --overwrite gets past the check
        main(["run", str(scenario), "--out", str(out), "--quiet", "--overwrite"])


def test_animate_checks_its_output_before_rendering(tmp_path, capsys) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "trajectories.nc").write_bytes(b"")  # unreadable: rendering would fail on it
    blocker = tmp_path / "notes.txt"
    blocker.write_text("mine")
    for out, match in (
        (blocker / "a.mp4", "notes.txt is a file, so no folder"),
        (tmp_path / "dir.mp4", "is a folder; give --out a file name"),
    ):
        if out.name == "dir.mp4":
            out.mkdir()
        assert main(["animate", str(run), "--out", str(out), "--quiet"]) == 2
        errors = _error_lines(capsys)
        assert len(errors) == 1 and match in errors[0], errors
    assert blocker.read_text() == "mine"
    # A writable --out gets as far as reading the run (which this fake one fails).
    assert main(["animate", str(run), "--out", str(tmp_path / "ok.mp4"), "--quiet"]) == 2
    errors = _error_lines(capsys)
    assert len(errors) == 1 and "cannot be read" in errors[0], errors
    assert not (tmp_path / "ok.mp4").exists()
