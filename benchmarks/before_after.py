"""Before/after on the fault-free paths: this tree against an earlier revision, in one run.

    .venv/bin/python benchmarks/before_after.py [--base REV] [--repeats 3]

Checks out ``REV`` (default: the last commit of version 0.1, before the redesign) into a
temporary git worktree and times the same runs with each tree's ``quadmanip`` on the same
interpreter, alternating the two trees run by run so a change in the machine's load hits
both alike. Each timing is one fresh process that imports quadmanip, loads the scenario,
runs ``simulate`` once to warm up (compiling kernels into the shared cache the first
time) and then times a second ``simulate``. Prints the medians and the ratio
after/before per case, then one JSON line; a ratio above 1 means slower now.
"""

from __future__ import annotations

import argparse
import json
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
t = time.perf_counter()
r = quadmanip.simulate(s)
print(json.dumps({{"wall": time.perf_counter() - t, "status": r.status}}))
"""


def _time(src: Path, case: tuple) -> float:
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
    return float(row["wall"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=BASE, help="the revision to compare against")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base_tree = Path(tmp) / "base"
        subprocess.run(
            [
                "git",
                "-C",
                str(ROOT),
                "worktree",
                "add",
                "-q",
                "--detach",
                str(base_tree),
                args.base,
            ],
            check=True,
        )
        try:
            trees = {"before": base_tree / "src", "after": ROOT / "src"}
            results: dict[str, dict[str, float]] = {}
            print(f"{'case':38s} {'before s':>9s} {'after s':>9s} {'after/before':>13s}")
            for label, case in CASES.items():
                times: dict[str, list[float]] = {"before": [], "after": []}
                for _ in range(args.repeats):
                    for which, src in trees.items():
                        times[which].append(_time(src, case))
                before = statistics.median(times["before"])
                after = statistics.median(times["after"])
                results[label] = {"before_s": before, "after_s": after, "ratio": after / before}
                print(f"{label:38s} {before:9.3f} {after:9.3f} {after / before:13.2f}")
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base_tree)],
                check=False,
            )
    print(json.dumps({"base": args.base, "repeats": args.repeats, "cases": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
