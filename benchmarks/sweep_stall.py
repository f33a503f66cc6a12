"""Issue 12, item 3: the shipped sweep end to end, before and after "unphysical", in one run.

    .venv/bin/python benchmarks/sweep_stall.py [--base REV] [--workers 2] [--repeats 1]

Runs ``quadmanip sweep sweeps/example1_gains.toml --workers N --quiet`` as a fresh process
into an empty folder, once with the package of ``REV`` (default: the last commit before the
"unphysical" event, exported with ``git archive``; no git state changes) and once with this
tree, alternating the two ``repeats`` times so a change in the machine's load hits both
alike. Prints, per tree, the median end-to-end wall time, the runs' summed wall time, the
status counts and the time spent in runs that ended "stalled"; then the targets:

* end to end at least 3× faster than before (ratio of the medians);
* no run ends "stalled";
* every run that did not stall before ends exactly as before (status, sim_time, steps,
  formation_time, min_pair_distance, max_tilt_deg): the criterion changes only the runs
  that used to stall;

and one JSON line. Takes a few minutes (the "before" sweep alone about 3 on 2 cores).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SWEEP = ROOT / "sweeps" / "example1_gains.toml"
#: The last commit before issue 12's "unphysical" event (its sweeps stall).
BASE = "67585dc"
TARGET_SPEEDUP = 3.0
SAME = ["status", "sim_time", "steps", "formation_time", "min_pair_distance", "max_tilt_deg"]
CLI = "import sys; from quadmanip.cli import main; sys.exit(main(sys.argv[1:]))"


def _export(rev: str, into: Path) -> Path:
    """The ``src`` tree of ``rev`` under ``into`` (``git archive``: reads the repository only)."""
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", rev, "src"],
        check=True,
        capture_output=True,
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return into / "src"


WARM = (
    "import warnings; warnings.simplefilter('ignore'); import quadmanip; "
    "quadmanip.simulate(quadmanip.load_scenario('example1', overrides={'duration': 0.05}))"
)


def _warm(src: Path) -> None:
    """Load (or compile into the shared cache) the tree's kernels before any timing."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    subprocess.run([sys.executable, "-c", WARM], env=env, check=True, cwd=tempfile.gettempdir())


def _sweep(src: Path, out: Path, workers: int) -> tuple[float, Any]:
    """End-to-end wall time of one sweep with the package under ``src``, and its table."""
    import pandas as pd

    env = {**os.environ, "PYTHONPATH": str(src)}
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", CLI, "sweep", str(SWEEP), "--out", str(out)]
        + ["--workers", str(workers), "--quiet"],
        env=env,
        capture_output=True,
        text=True,
        cwd=tempfile.gettempdir(),
    )
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"the sweep failed with {src}:\n{done.stderr[-2000:]}")
    return wall, pd.read_parquet(out / "runs.parquet")


def _unchanged(before: Any, after: Any) -> tuple[int, int]:
    """(rows equal in SAME, rows compared): the runs that did not stall before."""
    a = before.set_index("run_id")
    b = after.set_index("run_id").reindex(a.index)
    kept = a["status"] != "stalled"
    left, right = a.loc[kept, SAME], b.loc[kept, SAME]
    equal = (left == right) | (left.isna() & right.isna())
    return int(equal.all(axis=1).sum()), int(kept.sum())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=BASE, help="the revision to compare against")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    walls: dict[str, list[float]] = {"before": [], "after": []}
    tables: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="quadmanip-sweep-stall-") as tmp:
        trees = {"before": _export(args.base, Path(tmp) / "base"), "after": ROOT / "src"}
        for src in trees.values():
            _warm(src)
        for k in range(args.repeats):
            for which, src in trees.items():
                wall, table = _sweep(src, Path(tmp) / f"{which}-{k}", args.workers)
                walls[which].append(wall)
                tables[which] = table
                print(f"  {which} #{k + 1}: {wall:.1f} s end to end", flush=True)
    report: dict[str, Any] = {"base": args.base, "workers": args.workers, "repeats": args.repeats}
    print(f"\n{'':8s} {'wall s':>8s} {'runs s':>8s} {'stalled s':>10s}  statuses")
    for which in ("before", "after"):
        t = tables[which]
        counts = {str(s): int(n) for s, n in t["status"].value_counts().sort_index().items()}
        stalled_s = float(t.loc[t["status"] == "stalled", "run_wall_time"].sum())
        wall = statistics.median(walls[which])
        runs_s = float(t["run_wall_time"].sum())
        text = ", ".join(f"{n} {s}" for s, n in counts.items())
        print(f"{which:8s} {wall:8.1f} {runs_s:8.1f} {stalled_s:10.1f}  {text}")
        report[which] = {"wall_s": wall, "runs_s": runs_s, "stalled_s": stalled_s, **counts}
    speedup = report["before"]["wall_s"] / report["after"]["wall_s"]
    stalled = int((tables["after"]["status"] == "stalled").sum())
    same, compared = _unchanged(tables["before"], tables["after"])
    checks = [
        (
            "end to end",
            f"{speedup:.2f}× faster",
            f"≥ {TARGET_SPEEDUP:g}×",
            speedup >= TARGET_SPEEDUP,
        ),
        ("stalled runs", str(stalled), "0", stalled == 0),
        ("other runs unchanged", f"{same}/{compared}", f"{compared}/{compared}", same == compared),
    ]
    print()
    for name, value, target, ok in checks:
        print(
            f"{name:22s} measured {value:>14s}   target {target:>8s}   {'PASS' if ok else 'FAIL'}"
        )
    report.update(speedup=speedup, stalled=stalled, unchanged=same, compared=compared)
    report["pass"] = all(ok for *_, ok in checks)
    print(json.dumps(report))
    return 0 if report["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
