"""Before/after on the fault-free paths: this tree against an earlier revision, in one run.

    .venv/bin/python benchmarks/before_after.py [--base REV] [--repeats 3]

Extracts ``REV``'s ``src/`` (default: the last commit of version 0.1, before the redesign)
into a temporary folder with ``git archive`` (nothing in the repository changes) and
times the same runs with each tree's ``quadmanip`` on the same interpreter, alternating
the two trees run by run so a change in the machine's load hits both alike. Each timing
is one fresh process that imports quadmanip, loads the scenario, runs ``simulate`` once
to warm up (compiling kernels into the shared cache the first time) and then times a
second ``simulate``. Prints the medians of the wall clock and of the process's CPU time
(which a machine shared with other work inflates less) and the ratios after/before per
case, then one JSON line; a ratio above 1 means slower now.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The last commit of version 0.1 (issue 7's clean-ups), before issues 10 and 11.
BASE = "a8f8011"

CASES = {
    "example1 (continuous, 60 s)": ("example1", {}, None),
    "example2-smooth (continuous, 50 s)": ("example2-smooth", {}, None),
    "swarm 100 (sampled 1 kHz, 1 s)": ("swarm", {"duration": 1.0}, 100),
    "swarm 1000 (sampled 1 kHz, 0.5 s)": ("swarm", {"duration": 0.5}, 1000),
}

SCRIPT = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
import quadmanip
name, overrides, agents = json.loads(sys.argv[1])
kw = {{"agents": agents}} if agents else {{}}
s = quadmanip.load_scenario(name, overrides=overrides or None, **kw)
quadmanip.simulate(s)
t, c = time.perf_counter(), time.process_time()
r = quadmanip.simulate(s)
wall, cpu = time.perf_counter() - t, time.process_time() - c
print(json.dumps({{"wall": wall, "cpu": cpu, "status": r.status}}))
"""


def _time(src: Path, case: tuple) -> tuple[float, float]:
    """(wall, CPU) seconds of one warm ``simulate`` of ``case`` with the tree ``src``."""
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT.format(), json.dumps(case)],
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())},
        capture_output=True,
        text=True,
        check=True,
        cwd=tempfile.gettempdir(),
    )
    row = json.loads(out.stdout.strip().splitlines()[-1])
    if row["status"] != "completed":
        raise SystemExit(f"{case[0]} ended {row['status']} in {src}")
    return float(row["wall"]), float(row["cpu"])


def compare(
    trees: dict[str, Path], repeats: int, cases: dict[str, tuple] | None = None
) -> dict[str, dict[str, float]]:
    """Every case (of ``cases``, default all), the trees alternating run by run; prints
    and returns the medians."""
    results: dict[str, dict[str, float]] = {}
    print(
        f"{'case':38s} {'before s':>9s} {'after s':>9s} {'after/before':>13s}"
        f"   CPU: {'before':>7s} {'after':>7s} {'ratio':>6s}"
    )
    for label, case in (CASES if cases is None else cases).items():
        times: dict[str, list[tuple[float, float]]] = {"before": [], "after": []}
        for _ in range(repeats):
            for which, src in trees.items():
                times[which].append(_time(src, case))
        (wb, cb), (wa, ca) = (
            (statistics.median(t[0] for t in times[w]), statistics.median(t[1] for t in times[w]))
            for w in ("before", "after")
        )
        results[label] = {
            "before_s": wb,
            "after_s": wa,
            "ratio": wa / wb,
            "before_cpu_s": cb,
            "after_cpu_s": ca,
            "cpu_ratio": ca / cb,
        }
        print(
            f"{label:38s} {wb:9.3f} {wa:9.3f} {wa / wb:13.2f}"
            f"        {cb:7.3f} {ca:7.3f} {ca / cb:6.2f}"
        )
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=BASE, help="the revision to compare against")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", default="", help="only the cases whose label contains this text")
    args = parser.parse_args()
    cases = {k: v for k, v in CASES.items() if args.cases in k}
    if not cases:
        print(f"--cases: no case matches {args.cases!r}; the cases are {', '.join(CASES)}")
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        base_tree = Path(tmp) / "base"
        base_tree.mkdir()
        # the revision's src/ as files (git archive reads the repository, changes nothing)
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", "--format=tar", args.base, "src"],
            check=True,
            capture_output=True,
        )
        subprocess.run(["tar", "-x", "-C", str(base_tree)], input=archive.stdout, check=True)
        trees = {"before": base_tree / "src", "after": ROOT / "src"}
        results = compare(trees, args.repeats, cases)
    load = os.getloadavg()
    print(f"load average (1, 5, 15 min) at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(json.dumps({"base": args.base, "repeats": args.repeats, "load": load, "cases": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
