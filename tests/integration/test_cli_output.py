"""What `quadmanip run` tells its user (issue 10): the event that stopped a run, skipped
figures, and the one line before a kernel compile, in place of a silent stall."""

from __future__ import annotations

import json
import re

import casadi as ca
import pytest

import quadmanip.scenario.build
from quadmanip.cli import main
from quadmanip.model import compiled
from quadmanip.runfolder import FIGURES_MAX_AGENTS

FLIP = ["--set", "graph.weight=1.0", "--set", "velocity_graph.weight=1.0", "--duration", "4"]


def test_a_flip_names_the_agent_the_time_and_the_tilt(tmp_path, capsys) -> None:
    out = tmp_path / "flip"
    rc = main(["run", "example1", *FLIP, "--out", str(out), "--quiet", "--no-figures"])
    assert rc == 1
    stdout = capsys.readouterr().out
    lines = [line for line in stdout.splitlines() if line.startswith("event:")]
    assert len(lines) == 1, stdout
    match = re.fullmatch(
        r"event: flipped — agent (\d) at t = (\d\.\d+) s: (roll|pitch) (-?\d+\.\d)° "
        r"\(roll or pitch beyond 85 deg\)",
        lines[0],
    )
    assert match, lines[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "flipped"
    assert float(match[2]) == pytest.approx(summary["sim_time"], rel=1e-3)
    assert abs(float(match[4])) == pytest.approx(85.0, abs=0.5)  # located on the boundary
    assert abs(float(match[4])) <= summary["max_tilt_deg"] + 0.05


def test_a_completed_run_prints_no_event(tmp_path, capsys) -> None:
    rc = main(
        [
            "run",
            "example1",
            "--duration",
            "0.5",
            "--out",
            str(tmp_path / "ok"),
            "--quiet",
            "--no-figures",
        ]
    )
    assert rc == 0
    assert "event:" not in capsys.readouterr().out


def test_figures_skipped_for_a_large_team_are_said_once(tmp_path, capsys) -> None:
    n = FIGURES_MAX_AGENTS + 1
    out = tmp_path / "big"
    rc = main(
        [
            "run",
            "swarm",
            "--agents",
            str(n),
            "--duration",
            "0.2",
            "--set",
            "output.figures=true",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    captured = capsys.readouterr()
    lines = [line for line in captured.out.splitlines() if line.startswith("figures")]
    assert lines == [
        f"figures: skipped for {n} agents (more than {FIGURES_MAX_AGENTS}); "
        f"the data is in {out / 'trajectories.nc'}"
    ]
    assert "skipped" not in captured.err  # not a second time, as a warning
    assert not (out / "figures").exists()


def test_no_word_on_figures_when_asked_for_none(tmp_path, capsys) -> None:
    rc = main(
        [
            "run",
            "example1",
            "--duration",
            "0.5",
            "--out",
            str(tmp_path / "nofig"),
            "--quiet",
            "--no-figures",
        ]
    )
    assert rc == 0
    stdout = capsys.readouterr().out
    assert not any(line.startswith("figures") for line in stdout.splitlines())


def test_a_kernel_compile_is_announced_once_above_the_bar(tmp_path, capsys, monkeypatch) -> None:
    """A cache miss inside the run (a new cache folder) says so once, on a line of its own;
    the same run again, all cached, says nothing."""
    cache = tmp_path / "cache"
    real = quadmanip.scenario.build.simulate
    x = ca.SX.sym("x")

    def simulate_with_a_compile(scenario, progress=None, sink=None):
        with monkeypatch.context() as m:
            m.setenv("QUADMANIP_CACHE", str(cache))
            for name in ("first", "second"):  # two kernels of one robot: one line
                compiled.compile_function(ca.Function(name, [x], [2 * x]), robot="probe")
        return real(scenario, progress=progress, sink=sink)

    monkeypatch.setattr(quadmanip.scenario.build, "simulate", simulate_with_a_compile)
    line = f"quadmanip: compiling kernels for robot 'probe' (once, cached in {cache})"
    argv = [
        "run",
        "example1",
        "--duration",
        "0.5",
        "--no-figures",
        "--overwrite",
        "--out",
        str(tmp_path / "run"),
    ]
    assert main(argv) == 0
    err = capsys.readouterr().err
    frames = [f.strip() for f in re.split(r"[\r\n]", err) if f.strip()]
    assert frames.count(line) == 1, err  # a whole line, not inside a frame of the bar
    assert err.count("compiling") == 1
    assert any("s sim [" in f and f.startswith("100%") for f in frames)

    compiled._announced.clear()  # as a new process: the kernels are cached now
    assert main(argv) == 0
    assert "compiling" not in capsys.readouterr().err


def test_the_fast_paths_first_compile_names_the_robot(tmp_path, capsys, monkeypatch) -> None:
    """End to end: a new cache folder makes the sampled loop's kernels compile (~2 s)."""
    from quadmanip.sim.fast import team

    team.sampled_library.cache_clear()  # libraries loaded earlier in this process
    team.continuous_library.cache_clear()
    cache = tmp_path / "cache"
    monkeypatch.setenv("QUADMANIP_CACHE", str(cache))
    argv = [
        "run",
        "example2-smooth",
        "--set",
        "control.rate=2000.0",
        "--duration",
        "0.1",
        "--no-figures",
        "--quiet",
        "--overwrite",
        "--out",
        str(tmp_path / "run"),
    ]
    assert main(argv) == 0
    assert list(cache.glob("cl_samp_*.so"))
    err = capsys.readouterr().err
    line = f"quadmanip: compiling kernels for robot 'paper+component' (once, cached in {cache})"
    assert err.splitlines().count(line) == 1, err
    assert err.count("compiling") == 1
    compiled._announced.clear()
    assert main(argv) == 0
    assert "compiling" not in capsys.readouterr().err
