"""`quadmanip sweep` and `sweep-plot` refuse bad input (issue 10) without starting Dask.

A corpus of mutations of one good sweep file: every one exits 2 with one stderr line, no
traceback, and nothing created in --out. The cluster is never reached: ``_execute`` (the
only place that starts or uses one) is replaced by a function that fails the test.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from quadmanip.cli import main
from quadmanip.sweep import execute

ROOT = Path(__file__).resolve().parents[2]

GOOD = """\
name = "corpus"
base = "example1"
seed = 3
strict = false
[overrides]
duration = 0.5
[axes]
"graph.weight" = { values = [0.25, 0.5], also = ["velocity_graph.weight"] }
"avoidance.detection_radius" = { range = [6.0, 8.0, 2] }
"avoidance.safe_distance" = { random = "uniform", low = 1.5, high = 2.5, count = 2, zip = "z" }
"control.filter_time_constant" = { logrange = [0.02, 0.1, 2], zip = "z" }
[repetitions]
count = 2
position_jitter = 0.05
[execution]
workers = 2
run_timeout = 60.0
max_steps = 50000
[output]
trajectories = false
"""

REPS = "[repetitions]\ncount = 2\nposition_jitter = 0.05\n"
AXES_START, AXES_END = GOOD.index("[axes]"), GOOD.index("[repetitions]")


def _m(old: str, new: str) -> str:
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


def _top(line: str, remove: str = "") -> str:
    """``line`` at the top level (before any table header), ``remove`` taken out."""
    assert remove in GOOD
    return line + "\n" + GOOD.replace(remove, "", 1)


def _axes(text: str) -> str:
    return GOOD[:AXES_START] + "[axes]\n" + text + GOOD[AXES_END:]


SEED, RANGE, RANDOM = "seed = 3", "range = [6.0, 8.0, 2]", "low = 1.5, high = 2.5, count = 2"
VALUES, ALSO = "values = [0.25, 0.5]", 'also = ["velocity_graph.weight"]'
LOG, JITTER, COUNT = "logrange = [0.02, 0.1, 2]", "position_jitter = 0.05", "count = 2\n"

CORPUS: dict[str, str] = {
    "not TOML": _m(SEED, "seed = "),
    "empty file": "",
    "no base": _m('base = "example1"\n', ""),
    "unknown base": _m('base = "example1"', 'base = "exampel1"'),
    "base a number": _m('base = "example1"', "base = 1"),
    "name a number": _m('name = "corpus"', "name = 5"),
    "name empty": _m('name = "corpus"', 'name = ""'),
    "strict a string": _m("strict = false", 'strict = "yes"'),
    **{
        f"seed {v}": _m(SEED, f"seed = {v}")
        for v in ("nan", "inf", "-1", "1e308", "3.5", '"3"', "{ a = 1 }", "[3]", "1" + "0" * 30)
    },
    "override nan": _m("duration = 0.5", "duration = nan"),
    "override inf": _m("duration = 0.5", "duration = inf"),
    "override a table": _m("duration = 0.5", "duration = { a = 1 }"),
    "override unknown path": _m("duration = 0.5", "graph.colour = 1"),
    "overrides a string": _top('overrides = "x"', "[overrides]\nduration = 0.5\n"),
    "axes a list": _top("axes = [1, 2]", GOOD[AXES_START:AXES_END]),
    "axis unknown path": _axes('"graph.colour" = [1.0]\n'),
    "axis unknown key": _m(VALUES, VALUES + ", colour = 1"),
    "axis a number": _axes('"graph.weight" = 0.5\n'),
    "axis a string": _axes('"graph.weight" = "0.5"\n'),
    "axis an empty table": _axes('"graph.weight" = { zip = "a" }\n'),
    "values empty": _m(VALUES, "values = []"),
    "values a number": _m(VALUES, "values = 0.5"),
    "values nan": _m(VALUES, "values = [0.25, nan]"),
    "values inf": _m(VALUES, "values = [inf, 0.5]"),
    "values repeated": _m(VALUES, "values = [0.25, 0.25]"),
    "also a number": _m(ALSO, "also = 5"),
    "also empty string": _m(ALSO, 'also = [""]'),
    "also unknown path": _m(ALSO, 'also = ["velocity_graph.colour"]'),
    "also a column": _m(ALSO, 'also = ["seed"]'),
    "range start nan": _m(RANGE, "range = [nan, 8.0, 2]"),
    "range stop inf": _m(RANGE, "range = [6.0, inf, 2]"),
    "range num 0": _m(RANGE, "range = [6.0, 8.0, 0]"),
    "range num -1": _m(RANGE, "range = [6.0, 8.0, -1]"),
    "range num 1e308": _m(RANGE, "range = [6.0, 8.0, 1e308]"),
    "range num a string": _m(RANGE, 'range = [6.0, 8.0, "2"]'),
    "range num 2.5": _m(RANGE, "range = [6.0, 8.0, 2.5]"),
    "range too short": _m(RANGE, "range = [6.0, 8.0]"),
    "range too long": _m(RANGE, "range = [6.0, 8.0, 2, 3]"),
    "range a table": _m(RANGE, "range = { start = 6.0 }"),
    "range 1e308 wide": _m(RANGE, "range = [-1e308, 1e308, 3]"),
    "range start a string": _m(RANGE, 'range = ["6", 8.0, 2]'),
    "logrange start 0": _m(LOG, "logrange = [0.0, 0.1, 2]"),
    "logrange start -1": _m(LOG, "logrange = [-1.0, 0.1, 2]"),
    "random low nan": _m(RANDOM, "low = nan, high = 2.5, count = 2"),
    "random high inf": _m(RANDOM, "low = 1.5, high = inf, count = 2"),
    "random high < low": _m(RANDOM, "low = 2.5, high = 1.5, count = 2"),
    "random 1e308 wide": _m(RANDOM, "low = -1e308, high = 1e308, count = 2"),
    "random count 0": _m(RANDOM, "low = 1.5, high = 2.5, count = 0"),
    "random count -1": _m(RANDOM, "low = 1.5, high = 2.5, count = -1"),
    "random count 1e308": _m(RANDOM, "low = 1.5, high = 2.5, count = 1e308"),
    "random count a string": _m(RANDOM, 'low = 1.5, high = 2.5, count = "2"'),
    "random no count": _m(RANDOM, "low = 1.5, high = 2.5"),
    "random stray std": _m(RANDOM, RANDOM + ", std = 1.0"),
    "random unknown kind": _m('random = "uniform"', 'random = "gauss"'),
    "random kind a table": _m('random = "uniform"', "random = { a = 1 }"),
    "zip wrong lengths": _m(LOG, "logrange = [0.02, 0.1, 3]"),
    "zip a number": _m('zip = "z" }\n"control', 'zip = 1 }\n"control'),
    "grid of 1e12 runs": _axes(
        "".join(
            f'"{path}" = {{ range = [0.1, 1.0, 1000] }}\n'
            for path in (
                "graph.weight",
                "avoidance.detection_radius",
                "avoidance.safe_distance",
                "control.filter_time_constant",
            )
        )
    ),
    **{
        f"repetitions count {v}": _m(COUNT, f"count = {v}\n")
        for v in ("0", "-1", "nan", "inf", "1e308", '"2"', "{ a = 1 }", "1000000000000")
    },
    **{
        f"jitter {v}": _m(JITTER, f"position_jitter = {v}")
        for v in (
            "nan",
            "inf",
            "-1",
            '"x"',
            "[0.1, 0.1]",
            "[0.1, 0.1, 0.1, 0.1]",
            "{ a = 1 }",
            "[0.1, nan, 0.1]",
            "1e308",
            "[0.1, 1e5, 0.1]",
        )
    },
    "repetitions a number": _top("repetitions = 3", REPS),
    "repetitions unknown key": _m(COUNT, "counts = 2\n"),
    **{
        f"workers {v}": _m("workers = 2", f"workers = {v}")
        for v in ("0", "-1", "1e308", '"2"', "100000", "nan")
    },
    **{
        f"run_timeout {v}": _m("run_timeout = 60.0", f"run_timeout = {v}")
        for v in ("0", "-1", "nan", "inf", '"x"', "{ a = 1 }")
    },
    **{
        f"max_steps {v}": _m("max_steps = 50000", f"max_steps = {v}")
        for v in ("0", "-1", "1e308", "nan")
    },
    "dashboard a number": _m("max_steps = 50000", "max_steps = 50000\ndashboard = 5"),
    "scheduler a number": _m("max_steps = 50000", "max_steps = 50000\nscheduler = 5"),
    "execution unknown key": _m("workers = 2", "workerz = 2"),
    "execution a string": _top(
        'execution = "x"', "[execution]\nworkers = 2\nrun_timeout = 60.0\nmax_steps = 50000\n"
    ),
    "trajectories a string": _m("trajectories = false", 'trajectories = "yes"'),
    "trajectories 1": _m("trajectories = false", "trajectories = 1"),
    "output unknown key": _m("trajectories = false", "trajectory = true"),
    "unknown top key": _top("colour = 1"),
    "unknown section": GOOD + "[outputs]\ntrajectories = true\n",
    "arrays nested 40": _m(VALUES, "values = [" + "[" * 40 + "1.0" + "]" * 40 + "]"),
    "arrays nested 800": _m(VALUES, "values = [" + "[" * 800 + "]" * 800 + "]"),
    "tables nested 600": _m(VALUES, "values = [" + "{ a = " * 600 + "1" + " }" * 600 + "]"),
    "headers nested 1000": GOOD + "[" + ".".join(["axes", *["b"] * 1000]) + "]\nvalues = [1]\n",
    "key with a carriage return": _axes('"graph.wei\\rght" = [1.0]\n'),
    "key with an escape sequence": _axes('"graph.weight\\u001b[2J" = [1.0]\n'),
}


@pytest.fixture
def no_cluster(monkeypatch):
    """Fail the test if a sweep gets as far as running anything."""

    def refuse(*args, **kwargs):
        raise AssertionError("a refused sweep reached the cluster")

    monkeypatch.setattr(execute, "_execute", refuse)


def _sweep(tmp_path: Path, capsys, text: str, *extra: str) -> tuple[int, str, Path]:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    out = tmp_path / "out"
    code = main(["sweep", str(path), "--out", str(out), "--quiet", *extra])
    return code, capsys.readouterr().err, out


def test_the_good_file_gets_to_the_cluster(tmp_path, capsys, no_cluster) -> None:
    with pytest.raises(AssertionError, match="reached the cluster"):
        _sweep(tmp_path, capsys, GOOD)
    manifest = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert manifest["n_runs"] == 2 * 2 * 2 * 2  # weights × radii × zipped pair × repetitions


@pytest.mark.parametrize("case", list(CORPUS), ids=list(CORPUS))
def test_each_mutation_is_refused(tmp_path, capsys, no_cluster, case) -> None:
    code, err, out = _sweep(tmp_path, capsys, CORPUS[case])
    assert code == 2, err
    assert err.startswith("quadmanip: error: ") and err.count("\n") == 1, repr(err)
    assert err.rstrip("\n").isprintable(), repr(err)
    assert "Traceback" not in err
    assert not out.exists()  # nothing created


def test_the_worst_cases_from_a_real_process(tmp_path) -> None:
    """No traceback reaches stderr, whatever the Python recursion limit does."""
    for case in (
        "arrays nested 800",
        "headers nested 1000",
        "key with a carriage return",
        "grid of 1e12 runs",
    ):
        path = tmp_path / "sweep.toml"
        path.write_text(CORPUS[case])
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "quadmanip.cli",
                "sweep",
                str(path),
                "--out",
                str(tmp_path / "out"),
            ],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=ROOT,
        )
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------- the output folder
def _snapshot(root: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(root.rglob("*"))
    }


@pytest.mark.parametrize(
    ("layout", "match"),
    [
        (
            {
                "sweep.json": '{"name": "other", "n_runs": 3, "run_ids": ["a", "b", "c"]}',
                "runs.parquet": "table",
            },
            "holds another sweep ('other', 3 runs)",
        ),
        (
            {"sweep.json": '{"name": "corpus", "fingerprint": "0123", "n_runs": 1}'},
            "holds another sweep ('corpus', 1 run) (the sweep file changed since)",
        ),
        ({"sweep.json": "{not json"}, "sweep.json cannot be read"),
        ({"runs.parquet": "table"}, "holds sweep results but no sweep.json"),
        ({"runs/abc.json": "{}"}, "holds sweep results but no sweep.json"),
    ],
    ids=["other sweep", "edited sweep", "broken manifest", "table only", "rows only"],
)
def test_another_sweeps_folder_is_refused_and_left_alone(
    tmp_path, capsys, no_cluster, layout, match
) -> None:
    out = tmp_path / "out"
    for name, text in layout.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)
    before = _snapshot(out)
    code, err, _ = _sweep(tmp_path, capsys, GOOD)
    assert code == 2 and err.count("\n") == 1 and match in err, err
    assert "--overwrite" in err
    assert _snapshot(out) == before
    with pytest.raises(AssertionError, match="reached the cluster"):  # --overwrite: allowed
        _sweep(tmp_path, capsys, GOOD, "--overwrite")
    assert json.loads((out / "sweep.json").read_text())["name"] == "corpus"
    assert all(
        (out / name).read_text() == text
        for name, text in layout.items()
        if name.startswith("runs/")
    )  # row files are kept (the table is replaced)


@pytest.mark.parametrize(
    ("name", "folder"),
    [("runs", False), ("trajectories", False), ("runs.parquet", True), ("sweep.json", True)],
)
def test_something_in_the_way_is_refused_even_with_overwrite(
    tmp_path, capsys, no_cluster, name, folder
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    if folder:
        (out / name).mkdir()
    else:
        (out / name).write_text("x")
    for extra in ((), ("--overwrite",)):
        code, err, _ = _sweep(tmp_path, capsys, GOOD, *extra)
        assert code == 2 and err.count("\n") == 1 and "where the sweep writes" in err, err
    assert sorted(p.name for p in out.iterdir()) == [name]


def test_out_under_a_file_is_refused_before_anything(tmp_path, capsys, no_cluster) -> None:
    blocker = tmp_path / "notes.txt"
    blocker.write_text("mine")
    path = tmp_path / "sweep.toml"
    path.write_text(GOOD)
    code = main(["sweep", str(path), "--out", str(blocker / "sub"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "notes.txt is a file" in err, err
    assert blocker.read_text() == "mine"
    code = main(["sweep", str(path), "--out", str(blocker), "--quiet"])
    assert code == 2 and "is a file, not a folder" in capsys.readouterr().err


# ----------------------------------------------------------------- sweep-plot --out
def test_sweep_plot_checks_its_output_before_drawing(tmp_path, capsys) -> None:
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    folder = tmp_path / "sweep"
    folder.mkdir()
    pd.DataFrame(
        {
            "run_id": ["a", "b"],
            "index": [0, 1],
            "graph.weight": [0.25, 0.5],
            "status": ["completed", "completed"],
            "message": ["", ""],
            "formation_time": [3.0, 2.0],
        }
    ).to_parquet(folder / "runs.parquet")
    (folder / "sweep.json").write_text(
        json.dumps({"name": "fake", "axes": [{"path": "graph.weight", "also": [], "zip": None}]})
    )
    blocker = tmp_path / "notes.txt"
    blocker.write_text("mine")
    argv = ["sweep-plot", str(folder), "--x", "graph.weight", "--metric", "formation_time"]
    for out, match in (
        (blocker / "plot.png", "notes.txt is a file, so no folder"),
        (folder, "is a folder; give --out a file name"),
    ):
        assert main([*argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and match in err, err
    assert blocker.read_text() == "mine"
    assert sorted(p.name for p in folder.iterdir()) == ["runs.parquet", "sweep.json"]
    assert main([*argv, "--out", str(tmp_path / "new" / "plot.png")]) == 0  # the table is fine
    assert (tmp_path / "new" / "plot.png").read_bytes()[:4] == b"\x89PNG"
