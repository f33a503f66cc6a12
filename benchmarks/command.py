"""The whole command, as a user waits for it: process start to exit, before and after.

    .venv/bin/python benchmarks/command.py [--base REV] [--repeats 5] [--no-before]

Times four commands, each a fresh interpreter from start to exit (imports, the run, the
files, the figures, the worker processes' exit): ``quadmanip --help``, ``quadmanip check
example1``, ``quadmanip run example1 --no-figures`` and ``quadmanip run example1``
(``--quiet``, into a temporary folder). The "before" column is the tree of ``REV``
(default: the commit before issue 12's item 2), exported with ``git archive`` into a
temporary folder and run on the same interpreter; the two trees alternate run by run, so
a change in the machine's load hits both alike. Each command runs once untimed first
(writing bytecode, loading the kernel cache). Bytecode is written as on a user's machine
(``PYTHONDONTWRITEBYTECODE`` is removed for the children).

Prints per command the median wall time of each tree, the ratio after/before, the median
CPU time of each tree (the process and its children, user + system: another load on the
machine stretches wall time far more than CPU time), the target and the verdict on the
wall median; then one JSON line. Targets (issue 12, 2-core
machine): ``--help`` ≤ 0.3 s, ``run example1 --no-figures`` ≤ 1.0 s, ``run example1``
≤ 1.5 s; ``check`` has none.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The last commit before issue 12's item 2 (lazy imports, NetCDF, figures in workers).
BASE = "68a5331"

#: label -> (quadmanip arguments, target seconds or None); OUT is the run's folder.
CASES: dict[str, tuple[list[str], float | None]] = {
    "quadmanip --help": (["--help"], 0.3),
    "quadmanip check example1": (["check", "example1"], None),
    "quadmanip run example1 --no-figures": (
        ["run", "example1", "--quiet", "--no-figures", "--overwrite", "--out", "OUT"],
        1.0,
    ),
    "quadmanip run example1": (["run", "example1", "--quiet", "--overwrite", "--out", "OUT"], 1.5),
}

#: The console script's body (``quadmanip = "quadmanip.cli:main"``), on PYTHONPATH's tree.
ENTRY = "import sys; from quadmanip.cli import main; sys.exit(main())"


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _time(src: Path, argv: list[str], out: Path) -> tuple[float, float]:
    """(wall, cpu) seconds of one fresh process running ``quadmanip argv`` on ``src``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(src)
    args = [str(out) if a == "OUT" else a for a in argv]
    cpu = _children_cpu()
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", ENTRY, *args],
        env=env,
        capture_output=True,
        text=True,
        cwd=tempfile.gettempdir(),
    )
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"quadmanip {' '.join(args)} failed in {src}:\n{done.stderr[-2000:]}")
    return wall, _children_cpu() - cpu


def _export(rev: str, into: Path) -> Path:
    """The ``src`` folder of revision ``rev``, exported (no change to the repository)."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "src"], capture_output=True, check=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into / "src"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default=BASE, help=f"the 'before' revision (default {BASE})")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per tree (default 5)")
    parser.add_argument("--no-before", action="store_true", help="time this tree only")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    rows: dict[str, dict[str, float | str | None]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"after": ROOT / "src"}
        if not args.no_before:
            trees = {"before": _export(args.base, Path(tmp)), **trees}
        print(
            f"{'command':38s} {'before s':>9s} {'after s':>8s} {'ratio':>6s} "
            f"{'cpu s b/a':>11s} {'target':>7s}  verdict"
        )
        for label, (argv, target) in CASES.items():
            out = Path(tmp) / "run"
            for src in trees.values():  # warm: bytecode, kernel cache, page cache
                _time(src, argv, out)
            walls: dict[str, list[float]] = {name: [] for name in trees}
            cpus: dict[str, list[float]] = {name: [] for name in trees}
            for _ in range(args.repeats):
                for name, src in trees.items():
                    wall, cpu = _time(src, argv, out)
                    walls[name].append(wall)
                    cpus[name].append(cpu)
            after = statistics.median(walls["after"])
            before = statistics.median(walls["before"]) if "before" in walls else None
            cpu_after = statistics.median(cpus["after"])
            cpu_before = statistics.median(cpus["before"]) if "before" in cpus else None
            verdict = "-" if target is None else ("met" if after <= target else "NOT met")
            rows[label] = {
                "before_s": before,
                "after_s": after,
                "before_cpu_s": cpu_before,
                "after_cpu_s": cpu_after,
                "target_s": target,
                "verdict": verdict,
            }
            before_text = f"{before:9.2f}" if before is not None else f"{'-':>9s}"
            ratio = f"{after / before:6.2f}" if before else f"{'-':>6s}"
            cpu_text = f"{cpu_after:11.2f}"
            if cpu_before is not None:
                cpu_text = f"{cpu_before:5.2f}/{cpu_after:<5.2f}"
            target_text = f"≤ {target:g} s" if target is not None else "-"
            print(
                f"{label:38s} {before_text} {after:8.2f} {ratio} "
                f"{cpu_text} {target_text:>7s}  {verdict}"
            )
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(
        f"medians of {args.repeats}; {cores} cores; load average {load:.1f} before, "
        f"{os.getloadavg()[0]:.1f} after (other processes stretch wall times)"
    )
    print(json.dumps({"base": None if args.no_before else args.base, "cases": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
