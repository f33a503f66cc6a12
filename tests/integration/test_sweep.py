"""`quadmanip sweep` on a real Dask LocalCluster (2 worker processes).

Runs are Example 1 cut to 0.5-1 s. A point with r = 9 m > R = 8 m is rejected by the
scenario checks at run time, so every small sweep also holds failing runs.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
distributed = pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from quadmanip.errors import QuadmanipInputError  # noqa: E402
from quadmanip.sweep.execute import (  # noqa: E402
    ROWS_DIR,
    TABLE_NAME,
    RunTask,
    read_table,
    run_one,
    run_sweep,
)
from quadmanip.sweep.plot import sweep_plot  # noqa: E402
from quadmanip.sweep.spec import load_sweep, parse_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]

SMALL = """
base = "example1"
seed = 7
[overrides]
duration = 0.5
[axes]
"graph.weight" = { values = [0.25, 0.5], also = ["velocity_graph.weight"] }
"avoidance.safe_distance" = [2.0, 9.0]   # 9 m > R = 8 m: invalid when the run loads it
[repetitions]
count = 2
position_jitter = 0.05
"""

# Longer, so that a kill lands mid-sweep.
KILLABLE = """
base = "example1"
seed = 11
[overrides]
duration = 1.0
[axes]
"avoidance.detection_radius" = [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
[repetitions]
count = 1
position_jitter = 0.02
"""

WALL = ["wall_time", "run_wall_time"]


def _row_files(out: Path) -> list[Path]:
    """Finished rows only: not the hidden temporary files of a row being written."""
    return [p for p in (out / ROWS_DIR).glob("*.json") if not p.name.startswith(".")]


def _comparable(frame):
    return frame.drop(columns=WALL).sort_values("run_id").reset_index(drop=True)


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    dask_client = Client(cluster)
    yield dask_client
    dask_client.close()
    cluster.close()


@pytest.fixture(scope="module")
def small(client, tmp_path_factory):
    """The small sweep, run once: (spec, output folder, outcome)."""
    out = tmp_path_factory.mktemp("small")
    spec = parse_sweep(SMALL, label="small.toml")
    outcome = run_sweep(spec, out, client=client, progress=False)
    return spec, out, outcome


def test_small_sweep_table_has_one_row_per_run(small):
    spec, out, outcome = small
    table = read_table(out)
    assert outcome.total == outcome.ran == len(table) == 8 and outcome.skipped == 0
    assert len(_row_files(out)) == 8
    assert list(table["run_id"]) == [r.run_id for r in spec.runs]  # run order
    assert table["run_id"].is_unique
    for column in [
        "run_id",
        "index",
        "repetition",
        "seed",
        "graph.weight",
        "velocity_graph.weight",
        "avoidance.safe_distance",
        "status",
        "message",
        "min_pair_distance",
        "formation_error_final",
        "formation_time",
        "max_tilt_deg",
        "collisions",
        "wall_time",
        "run_wall_time",
        "events",
    ]:
        assert column in table.columns, column
    # The grid: 2 weights × 2 safe distances × 2 repetitions, the linked weight follows.
    got = sorted(
        zip(
            table["graph.weight"],
            table["avoidance.safe_distance"],
            table["repetition"],
            strict=True,
        )
    )
    assert got == sorted((w, r, k) for w in (0.25, 0.5) for r in (2.0, 9.0) for k in (0, 1))
    assert (table["velocity_graph.weight"] == table["graph.weight"]).all()
    seeds = [
        int(np.random.SeedSequence(7, spawn_key=(i,)).generate_state(1, np.uint32)[0])
        for i in range(8)
    ]
    assert list(table["seed"]) == seeds


def test_a_failing_run_is_a_row_not_a_crash(small):
    _, out, outcome = small
    table = read_table(out)
    bad = table[table["avoidance.safe_distance"] == 9.0]
    good = table[table["avoidance.safe_distance"] == 2.0]
    assert len(bad) == 4 and (bad["status"] == "invalid").all()
    assert bad["message"].str.contains("safe_distance").all()
    assert bad["min_pair_distance"].isna().all()
    assert len(good) == 4 and (good["status"] == "completed").all()
    assert (good["sim_time"] == 0.5).all() and good["min_pair_distance"].notna().all()
    assert outcome.counts == {"completed": 4, "invalid": 4}


def test_repetitions_jitter_the_starts(small):
    _, out, _ = small
    good = read_table(out).query("`avoidance.safe_distance` == 2.0")
    for _, point in good.groupby("graph.weight"):
        assert point["min_pair_distance"].nunique() == 2  # two different draws


def test_same_seed_gives_the_same_numbers_and_resume_skips(small, client, tmp_path):
    spec, out, _ = small
    again = run_sweep(
        parse_sweep(SMALL, label="small.toml"), tmp_path, client=client, progress=False
    )
    assert again.ran == 8
    pd.testing.assert_frame_equal(_comparable(read_table(out)), _comparable(read_table(tmp_path)))

    before = pd.read_parquet(tmp_path / TABLE_NAME)
    resumed = run_sweep(spec, tmp_path, client=client, progress=False)
    assert (resumed.ran, resumed.skipped) == (0, 8)
    pd.testing.assert_frame_equal(read_table(tmp_path), before)  # nothing ran, nothing changed

    other = parse_sweep(SMALL.replace("seed = 7", "seed = 8"), label="small.toml")
    assert {r.run_id for r in other.runs}.isdisjoint(r.run_id for r in spec.runs)
    assert [r.seed for r in other.runs] != [r.seed for r in spec.runs]


def test_sweep_plot_writes_heatmap_and_lines(small, tmp_path):
    _, out, _ = small
    heat = sweep_plot(out, x="graph.weight", y="safe_distance", metric="min_pair_distance")
    assert heat == out / "sweep_min_pair_distance.png"
    status = sweep_plot(
        out,
        x="graph.weight",
        y="avoidance.safe_distance",
        metric="status",
        out=tmp_path / "status.png",
    )
    # "weight" names graph.weight (its linked velocity_graph.weight is the same axis).
    assert sweep_plot(out, x="weight", metric="status", out=tmp_path / "w.png").is_file()
    with pytest.raises(QuadmanipInputError, match="not a column of the sweep table"):
        sweep_plot(out, x="graph.wieght", metric="status")
    with pytest.raises(QuadmanipInputError, match="not a numeric column"):
        sweep_plot(out, x="graph.weight", metric="message")
    line = sweep_plot(out, x="graph.weight", metric="max_tilt_deg", out=tmp_path / "line.png")
    for path in (heat, status, line):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_step_and_wall_budgets_stop_a_run_as_a_row():
    spec = parse_sweep(SMALL, label="small.toml")
    run = spec.runs[0]  # a valid point
    common = {"base_kind": spec.base_kind, "base_ref": spec.base_ref, "base_text": spec.base_text}
    stalled = run_one(RunTask(run=run, max_steps=400, **common))["row"]
    assert stalled["status"] == "stalled"
    assert stalled["message"].startswith("stopped after max_steps = 400 solver steps at t = ")
    assert stalled["sim_time"] < 0.5  # the summary covers what was simulated, no more
    timeout = run_one(RunTask(run=run, timeout=1e-3, **common))["row"]
    assert timeout["status"] == "timeout" and "run_timeout = 0.001 s" in timeout["message"]
    ok = run_one(RunTask(run=run, max_steps=100_000, timeout=600, **common))["row"]
    assert ok["status"] == "completed" and ok["message"] == ""
    assert ok["seed"] == run.seed and ok["graph.weight"] == 0.25


def test_sweep_plot_refuses_an_unwritable_out_before_drawing(small, tmp_path):
    _, out, _ = small
    blocker = tmp_path / "file"
    blocker.write_text("mine")
    with pytest.raises(QuadmanipInputError, match="file is a file, so no folder"):
        sweep_plot(out, x="graph.weight", metric="status", out=blocker / "x.png")
    with pytest.raises(QuadmanipInputError, match="is a folder"):
        sweep_plot(out, x="graph.weight", metric="status", out=tmp_path)
    assert blocker.read_text() == "mine"


def _refuse_cluster(*args, **kwargs):
    raise AssertionError("a refused sweep reached the cluster")


def test_another_sweep_cannot_replace_a_folders_table(small, tmp_path, capsys, monkeypatch):
    import shutil

    from quadmanip.cli import main
    from quadmanip.sweep import execute

    spec, original, _ = small
    out = tmp_path / "copy"
    shutil.copytree(original, out)
    table = (out / TABLE_NAME).read_bytes()
    monkeypatch.setattr(execute, "_execute", _refuse_cluster)  # nothing below runs a run
    other = tmp_path / "other.toml"
    other.write_text(SMALL.replace("seed = 7", "seed = 8"))
    assert main(["sweep", str(other), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds another sweep ('sweep', 8 runs)" in err, err
    assert (out / TABLE_NAME).read_bytes() == table
    assert json.loads((out / "sweep.json").read_text())["run_ids"] == [r.run_id for r in spec.runs]

    same = tmp_path / "sweep.toml"  # the same sweep (name "sweep" from the file name) resumes
    same.write_text(SMALL)
    assert main(["sweep", str(same), "--out", str(out), "--quiet"]) == 0
    assert "0 ran now, 8 already done" in capsys.readouterr().out
    manifest = json.loads((out / "sweep.json").read_text())
    del manifest["fingerprint"]  # a folder written before fingerprints: name + run ids decide
    (out / "sweep.json").write_text(json.dumps(manifest))
    assert run_sweep(spec, out, progress=False).skipped == 8

    renamed = parse_sweep('name = "renamed"\n' + SMALL, label="renamed.toml")
    with pytest.raises(QuadmanipInputError, match="holds another sweep"):
        run_sweep(renamed, out, progress=False)
    reused = run_sweep(renamed, out, progress=False, overwrite=True)  # same run ids: reused
    assert (reused.ran, reused.skipped) == (0, 8)
    assert json.loads((out / "sweep.json").read_text())["name"] == "renamed"
    pd.testing.assert_frame_equal(read_table(out), read_table(original))


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "quadmanip.cli", *args]


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_clean_table(client, tmp_path):
    sweep_file = tmp_path / "killable.toml"
    sweep_file.write_text(KILLABLE)
    spec = load_sweep(sweep_file)
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    command = _cli("sweep", str(sweep_file), "--out", str(out), "--workers", "2", "--quiet")
    proc = subprocess.Popen(
        command,
        cwd=ROOT,
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    deadline = time.monotonic() + 60
    try:
        while not _row_files(out):
            assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
            assert time.monotonic() < deadline, "no run finished within 60 s"
            time.sleep(0.1)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep, its nannies and its workers
        proc.wait(timeout=30)
    done = len(_row_files(out))
    assert 1 <= done < len(spec.runs), "the kill came too late to interrupt anything"

    resumed = subprocess.run(
        command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
    )
    assert resumed.returncode == 0, resumed.stderr
    assert f"{done} already done" in resumed.stdout

    clean = tmp_path / "clean"
    run_sweep(spec, clean, client=client, progress=False)
    killed_table, clean_table = read_table(out), read_table(clean)
    assert len(killed_table) == len(spec.runs)
    assert (killed_table["status"] == "completed").all()
    pd.testing.assert_frame_equal(_comparable(killed_table), _comparable(clean_table))
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["run_ids"] == [r.run_id for r in spec.runs]
