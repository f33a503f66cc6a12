"""What the whole-body clearance (issue 13, item 3) costs next to the run it measures.

    .venv/bin/python benchmarks/clearance.py

For Example 2 with smooth references (4 agents, 2501 samples, plates) and the 100-agent
``swarm`` (601 samples), the median of three ``simulate()`` calls and of three clearance
computations (:func:`quadmanip.analysis.clearance_report.clearance_report` on a fresh
copy of the Result: shapes, broad phase, exact distances, assembly gap) in this process,
after a warm-up of each. Prints both, their ratio against the target (the clearance at
most :data:`TARGET` of the run's own wall time) and one JSON line.
"""

from __future__ import annotations

import copy
import json
import statistics
import time
import warnings

REPEATS = 3
TARGET = 0.25  # clearance / simulate


def _measure(name: str, agents: int | None) -> dict[str, float]:
    from quadmanip.analysis.clearance_report import clearance_report
    from quadmanip.scenario import load_scenario
    from quadmanip.scenario.build import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = load_scenario(name, agents=agents)
        result = simulate(scenario)  # warm-up: kernels compiled or loaded
        clearance_report(copy.copy(result))
        sim, clear = [], []
        for _ in range(REPEATS):
            start = time.perf_counter()
            result = simulate(scenario)
            sim.append(time.perf_counter() - start)
            fresh = copy.copy(result)  # not the cached report
            start = time.perf_counter()
            clearance_report(fresh)
            clear.append(time.perf_counter() - start)
    return {"simulate_s": statistics.median(sim), "clearance_s": statistics.median(clear)}


def main() -> None:
    rows = {
        "example2-smooth": _measure("example2-smooth", None),
        "swarm-100": _measure("swarm", 100),
    }
    print(
        f"{'run':18s} {'simulate [s]':>13s} {'clearance [s]':>14s} {'ratio':>7s}  target  verdict"
    )
    out = {}
    for name, row in rows.items():
        ratio = row["clearance_s"] / row["simulate_s"]
        verdict = "ok" if ratio <= TARGET else "MISSED"
        print(
            f"{name:18s} {row['simulate_s']:13.3f} {row['clearance_s']:14.3f} {ratio:7.3f}"
            f"  <= {TARGET:g}  {verdict}"
        )
        out[name] = {**row, "ratio": ratio, "target": TARGET, "verdict": verdict}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
