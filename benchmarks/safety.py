"""Safety filters' cost and effect (issue 13): the CBF against the potential.

    .venv/bin/python benchmarks/safety.py [--duration 1.0] [--repeats 3] [--compare]

* **throughput**: ``swarm --agents 1000`` (1 kHz sampled control), ``avoidance.kind``
  "apf" and "cbf" alternately, ``--repeats`` times each after a warm-up, in this one
  process: agent-steps per second of the stepping loop (wall minus build), the median of
  the repeats; the verdict is the ratio CBF/APF against the target (≥ 0.5).
* **QP**: the batched solver of control/safety/qp.py on 200 random 3-constraint
  problems against ``quadprog`` called once per problem (µs per problem).
* ``--compare`` (``--compare-only``: without the throughput): Examples 1, 2 and
  2-smooth in full, APF, the formation-aware potential and the CBF, and the swarm over
  ``--duration`` seconds (APF and CBF): min pair distance, min body clearance, formation
  error, assembly gap, rotor thrust range, max tilt, wall time, the CBF's counters, as
  the Markdown rows of docs/safety.md.

Prints a table, then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from typing import Any

TARGET_RATIO = 0.5
KINDS = ("apf", "cbf")


def _load(name: str, kind: str, agents: int | None = None, **overrides: Any) -> Any:
    from quadmanip.scenario import load_scenario

    over = {"avoidance.kind": kind, **overrides}
    if agents is None:
        return load_scenario(name, overrides=over)
    return load_scenario(name, agents=agents, overrides=over)


def throughput(agents: int, duration: float, repeats: int) -> dict[str, Any]:
    """Median agent-steps per second of the swarm under each filter, interleaved."""
    from quadmanip.scenario.build import simulate

    scenarios = {k: _load("swarm", k, agents, duration=duration) for k in KINDS}
    for scn in scenarios.values():  # libraries loaded, caches warm
        simulate(scn.model_copy(update={"duration": 0.005}))
    rates: dict[str, list[float]] = {k: [] for k in KINDS}
    last: dict[str, Any] = {}
    for _ in range(repeats):
        for kind in KINDS:
            start = time.perf_counter()
            result = simulate(scenarios[kind])
            wall = time.perf_counter() - start - float(result.extra.get("build_time", 0.0))
            rates[kind].append(result.steps * agents / wall)
            last[kind] = result
    med = {k: statistics.median(v) for k, v in rates.items()}
    ratio = med["cbf"] / med["apf"]
    counts = last["cbf"].extra.get("safety_filter") or {}
    return {
        "agents": agents,
        "duration": duration,
        "agent_steps_per_s": med,
        "all": rates,
        "ratio": ratio,
        "target": TARGET_RATIO,
        "verdict": "pass" if ratio >= TARGET_RATIO else "FAIL",
        "status": {k: r.status for k, r in last.items()},
        "cbf_active_evaluations": counts.get("active_evaluations"),
        "cbf_infeasible_evaluations": counts.get("infeasible_evaluations"),
    }


def qp_speed(problems: int = 200, width: int = 3, repeats: int = 5) -> dict[str, Any]:
    """The batched least-correction QP against quadprog called once per problem (the
    same random problems; medians of ``repeats``), in microseconds per problem."""
    import numpy as np

    from quadmanip.control.safety import least_correction

    rng = np.random.default_rng(0)
    a = rng.normal(size=(problems, width, 3))
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    b = rng.normal(size=(problems, width))
    valid = np.ones((problems, width), dtype=bool)
    batched, looped = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        least_correction(a, b, valid)
        batched.append((time.perf_counter() - start) / problems * 1e6)
    try:
        import quadprog
    except ImportError:
        return {"problems": problems, "width": width, "batched_us": statistics.median(batched)}
    eye, zero = np.eye(3), np.zeros(3)
    for _ in range(repeats):
        start = time.perf_counter()
        for k in range(problems):
            try:
                quadprog.solve_qp(eye, zero, a[k].T.copy(), b[k].copy())
            except ValueError:
                pass
        looped.append((time.perf_counter() - start) / problems * 1e6)
    return {
        "problems": problems,
        "width": width,
        "batched_us": statistics.median(batched),
        "quadprog_us": statistics.median(looped),
    }


def _row(label: str, kind: str, result: Any) -> dict[str, Any]:
    from quadmanip.analysis.metrics import summarize

    s = summarize(result)
    row = {
        "run": label,
        "kind": kind,
        "status": s["status"],
        "min_pair_distance": s["min_pair_distance"],
        "collisions": s["collisions"],
        "formation_error_final": s["formation_error_final"],
        "formation_time": s["formation_time"],
        "thrust": (s["rotor_thrust_min"], s["rotor_thrust_max"]),
        "max_tilt_deg": s["max_tilt_deg"],
        "wall_time": s["wall_time"],
        "min_body_clearance": s.get("min_body_clearance"),
        "assembly_gap": s.get("assembly_gap"),
    }
    counts = s.get("safety_filter")
    if counts:
        row["cbf"] = {k: counts[k] for k in ("active_evaluations", "infeasible_evaluations")}
    return row


def compare(duration: float) -> list[dict[str, Any]]:
    from quadmanip.scenario.build import simulate

    rows = []
    kinds = (*KINDS[:1], "apf_formation", *KINDS[1:])
    runs = [(n, n, None, {}, kinds) for n in ("example1", "example2", "example2-smooth")]
    swarm = (f"swarm 1000 ({duration:g} s)", "swarm", 1000, {"duration": duration}, KINDS)
    runs.append(swarm)
    for label, name, agents, over, which in runs:
        for kind in which:
            rows.append(_row(label, kind, simulate(_load(name, kind, agents, **over))))
    return rows


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    if isinstance(v, tuple):
        return "…".join(_fmt(x) for x in v)
    return str(v)


def report_throughput(tp: dict[str, Any], repeats: int) -> None:
    print(f"swarm --agents {tp['agents']}, {tp['duration']:g} s simulated, median of {repeats}:")
    for kind in KINDS:
        print(f"  {kind}: {tp['agent_steps_per_s'][kind]:,.0f} agent-steps/s")
    print(
        f"  CBF/APF throughput ratio {tp['ratio']:.3f} (target >= {TARGET_RATIO}): {tp['verdict']}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agents", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--compare", action="store_true")
    parser.add_argument("--compare-only", action="store_true", help="skip the throughput")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    out: dict[str, Any] = {}
    if not args.compare_only:
        out["throughput"] = throughput(args.agents, args.duration, args.repeats)
        report_throughput(out["throughput"], args.repeats)
    out["qp"] = qp = qp_speed()
    line = f"QP, {qp['problems']} problems of {qp['width']} constraints: batched "
    line += f"{qp['batched_us']:.1f} µs/problem"
    if "quadprog_us" in qp:
        line += f", quadprog one call each {qp['quadprog_us']:.1f} µs/problem"
    print(line)
    if args.compare or args.compare_only:
        rows = compare(args.duration)
        out["compare"] = rows
        keys = (
            "min_pair_distance",
            "min_body_clearance",
            "formation_error_final",
            "assembly_gap",
            "thrust",
            "max_tilt_deg",
            "wall_time",
        )
        print("| run | filter | status | " + " | ".join(keys) + " |")
        print("|---|---|---|" + "---|" * len(keys))
        for r in rows:
            print(
                f"| {r['run']} | {r['kind']} | {r['status']} | "
                + " | ".join(_fmt(r[k]) for k in keys)
                + " |"
            )
    print(json.dumps(out, default=str))


if __name__ == "__main__":
    main()
